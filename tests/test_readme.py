"""Every ```python block of README.md runs as written, each in a fresh interpreter.

Convention: a block containing a line ``# test: skip`` is not run (for snippets that need what a
test machine lacks, e.g. a trained model); use it sparingly. Blocks run in an empty temporary
directory with the repository's package first on the path, so files they write go nowhere.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP_MARK = "# test: skip"


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``(line number, code)`` of every fenced ```python block of ``text``."""
    blocks = []
    for match in re.finditer(r"^```python[ \t]*\n(.*?)^```[ \t]*$", text, flags=re.MULTILINE | re.DOTALL):
        blocks.append((text.count("\n", 0, match.start()) + 1, match.group(1)))
    return blocks


BLOCKS = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))


def test_the_extractor_finds_every_python_block():
    text = "a\n```python\nx = 1\n```\n```bash\nls\n```\n```python\ny = 2\n# test: skip\n```\n"
    assert python_blocks(text) == [(2, "x = 1\n"), (8, "y = 2\n# test: skip\n")]
    assert BLOCKS, "README.md has no python block"


@pytest.mark.slow
@pytest.mark.parametrize(("line", "code"), BLOCKS, ids=[f"README.md:{line}" for line, _ in BLOCKS])
def test_readme_snippet_runs(line, code, tmp_path):
    if SKIP_MARK in code:
        pytest.skip(f"README.md:{line} is marked '{SKIP_MARK}'")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, f"README.md:{line} failed:\n{run.stderr[-3000:]}"
