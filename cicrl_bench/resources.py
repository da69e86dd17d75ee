"""Locating the data shipped with the package (the ``levels/`` folder)."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def levels_dir() -> Path:
    """The shipped ``levels/`` folder: ``cicrl_bench/levels`` in an installed wheel, or
    ``<repo>/levels`` in a source checkout. Raises ``FileNotFoundError`` if neither exists."""
    candidates = (_PACKAGE / "levels", _PACKAGE.parent / "levels")
    for path in candidates:
        if path.is_dir():
            return path
    raise FileNotFoundError(
        "cicrl_bench: the levels/ data folder is missing; looked in " + ", ".join(str(p) for p in candidates)
    )
