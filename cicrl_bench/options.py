"""Keyword options defined once: an env that forwards ``**options`` to the parts that use them.

Each option is defined, with its default, by the keyword-only parameters of the callable that uses
it (the lifetime's by ``LifetimeEnv.__init__``, a domain's by its source's ``__init__``). An env
built from several parts takes every one of their options, passes each to its part, refuses
unknown names, and shows them all in its signature.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


class OptionGroups:
    """Keyword options an env forwards, defined once each: by the keyword-only parameters (with their
    defaults) of the callables that use them, e.g. ``LifetimeEnv.__init__`` and a source's ``__init__``."""

    def __init__(self, owner: str, *groups: Callable[..., Any]):
        self.owner = owner
        self.groups = [
            tuple(p for p in inspect.signature(g).parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY)
            for g in groups
        ]
        self.names = tuple(p.name for group in self.groups for p in group)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"{owner}: option groups share names: {self.names}")

    def split(self, options: Mapping[str, Any]) -> list[dict[str, Any]]:
        """``options`` divided among the groups, each group's defaults filled in; ``TypeError`` for unknown names."""
        unknown = sorted(set(options) - set(self.names))
        if unknown:
            raise TypeError(
                f"{self.owner} got unexpected keyword argument(s) {', '.join(map(repr, unknown))}; "
                f"its options are: {', '.join(self.names)}"
            )
        return [
            {p.name: options.get(p.name, p.default) for p in group if p.name in options or p.default is not p.empty}
            for group in self.groups
        ]

    def signature(self, init: F) -> F:
        """Decorate ``init(self, ..., **options)``: its signature then lists every option it forwards."""
        own = [p for p in inspect.signature(init).parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        init.__signature__ = inspect.Signature([*own, *(p for group in self.groups for p in group)])  # type: ignore[attr-defined]
        return init
