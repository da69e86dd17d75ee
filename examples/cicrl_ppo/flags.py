"""Command-line flags from flat dataclasses of hyper-parameters: one ``--kebab-case`` flag per field,
its default and ``metadata["help"]`` shown by ``--help`` (CleanRL's pattern, without a dependency)."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Collection, Sequence
from typing import Any, TypeVar

T = TypeVar("T")
_TYPES = {"int": int, "float": float, "str": str}


def flag_parser(
    *classes: type, exclude: Collection[str] = (), description: str | None = None
) -> argparse.ArgumentParser:
    """A parser with a flag for every field of ``classes`` not named in ``exclude`` (first class wins a name)."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    seen: set[str] = set(exclude)
    for cls in classes:
        for f in dataclasses.fields(cls):
            if f.name in seen:
                continue
            seen.add(f.name)
            flag = "--" + f.name.replace("_", "-")
            help_text = f.metadata.get("help", "")
            kind: Any = f.type if isinstance(f.type, str) else f.type.__name__
            if kind == "bool":
                parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default, help=help_text)
            elif kind in _TYPES:
                parser.add_argument(flag, type=_TYPES[kind], default=f.default, help=help_text)
            else:
                raise TypeError(f"field {f.name!r} of {cls.__name__} is a {kind}; flags take int, float, str or bool")
    return parser


def take(cls: type[T], namespace: argparse.Namespace, **values: Any) -> T:
    """An instance of dataclass ``cls``: ``values``, else the parsed flag, else the field's default."""
    kwargs = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in values:
            kwargs[f.name] = values[f.name]
        elif hasattr(namespace, f.name):
            kwargs[f.name] = getattr(namespace, f.name)
    return cls(**kwargs)


def parse_flags(cls: type[T], argv: Sequence[str] | None = None, description: str | None = None) -> T:
    """An instance of dataclass ``cls`` built from ``argv`` (default: ``sys.argv[1:]``)."""
    return take(cls, flag_parser(cls, description=description).parse_args(argv))
