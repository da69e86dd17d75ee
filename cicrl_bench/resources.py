"""Locating and reading the data shipped with the package (the ``levels/`` folder)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ._checks import show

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


def read_json(path: Path) -> Any:
    """The JSON document in ``path``; anything that is not UTF-8 JSON within Python's limits
    (nesting depth, integer digits) raises ``ValueError`` naming the file (``OSError`` passes)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError(f"{path}: invalid JSON (nested too deeply)") from None
    except ValueError as exc:  # JSONDecodeError, or an integer literal beyond Python's digit limit
        raise ValueError(f"{path}: invalid JSON ({show(str(exc))})") from None
