"""The documentation pages: every ```python block runs as written, and the site builds with no warning.

Same convention as ``test_readme.py`` (``support.run_snippet``): a block containing a line
``# test: skip`` is not run; blocks run each in a fresh interpreter, in an empty temporary
directory, with the repository's package first on the path. The build runs
``sphinx-build -W --keep-going`` (warnings are errors) when Sphinx, myst-parser and furo are
installed (the ``docs`` extra), and is skipped otherwise.
"""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest
from support import ROOT, python_blocks, run_snippet

DOCS = ROOT / "docs"


def pages() -> list[Path]:
    """The Markdown pages of the site (build output and generated tables left out)."""
    return sorted(p for p in DOCS.rglob("*.md") if not {"_build", "_generated"} & set(p.relative_to(DOCS).parts))


BLOCKS = [
    (f"docs/{page.relative_to(DOCS).as_posix()}:{line}", code)
    for page in pages()
    for line, code in python_blocks(page.read_text(encoding="utf-8"))
]


def test_the_pages_have_python_blocks():
    names = {page.relative_to(DOCS).as_posix() for page in pages()}
    for page in ("getting-started.md", "lifetime.md", "metrics.md", "evaluating.md", "schedules.md"):
        assert page in names
        assert any(where.startswith(f"docs/{page}:") for where, _ in BLOCKS), f"{page} has no python block"


def test_the_kinetix_table_accounts_for_every_shipped_level():
    sys.path.insert(0, str(DOCS))
    try:
        import generated
    finally:
        sys.path.remove(str(DOCS))
    text = generated.kinetix_validation()
    for level in sorted((ROOT / "levels" / "kinetix").glob("*.json")):
        shown = re.search(rf"^\| {re.escape(level.stem)} \|", text, flags=re.MULTILINE)
        listed = f"`{level.stem}`:" in text
        assert shown or listed, f"{level.stem} is neither a row nor listed as stale"


@pytest.mark.slow
@pytest.mark.parametrize(("where", "code"), BLOCKS, ids=[where for where, _ in BLOCKS])
def test_docs_snippet_runs(where, code, tmp_path):
    run_snippet(code, where, tmp_path)


@pytest.mark.slow
def test_docs_build_without_warnings(tmp_path):
    for module in ("sphinx", "myst_parser", "furo"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed (pip install 'cicrl-bench[docs]')")
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html"]
    command += ["-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")]
    run = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"sphinx-build failed:\n{run.stderr[-5000:]}"
    assert (tmp_path / "html" / "index.html").is_file()
