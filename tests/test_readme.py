"""Every ```python block of README.md runs as written, each in a fresh interpreter.

Convention (``support.python_blocks`` / ``support.run_snippet``, shared with the docs' test): a block
containing a line ``# test: skip`` is not run (for snippets that need what a test machine lacks,
e.g. a trained model); use it sparingly. Blocks run in an empty temporary directory with the
repository's package first on the path, so files they write go nowhere.
"""

import pytest
from support import ROOT, python_blocks, run_snippet

BLOCKS = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))


def test_the_extractor_finds_every_python_block():
    text = "a\n```python\nx = 1\n```\n```bash\nls\n```\n```python\ny = 2\n# test: skip\n```\n"
    assert python_blocks(text) == [(2, "x = 1\n"), (8, "y = 2\n# test: skip\n")]
    assert BLOCKS, "README.md has no python block"


@pytest.mark.slow
@pytest.mark.parametrize(("line", "code"), BLOCKS, ids=[f"README.md:{line}" for line, _ in BLOCKS])
def test_readme_snippet_runs(line, code, tmp_path):
    run_snippet(code, f"README.md:{line}", tmp_path)
