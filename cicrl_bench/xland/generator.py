"""Procedural XLand-NS rulesets: backward chaining from a sampled goal, as XLand-MiniGrid does.

A goal is sampled first; its objects become the chain's open slots. For ``depth`` levels every
open slot is either pruned (with ``prune_prob``: the object is simply placed in the world) or
gets a production rule whose inputs become the next level's slots; the last level's inputs are
placed in the world. Each rule's inputs are new to the chain (the two inputs of a tile-near
rule, like the two objects of a tile-near goal, may be the same object, as in XLand-MiniGrid).
Then ``num_distractor_objects`` unrelated objects are placed, and up to
``num_distractor_rules`` distractor rules are added
(their inputs are placed too; they may consume objects the chain needs, making dead ends, and
their products are never chain objects). Every returned ruleset is proved solvable by
:mod:`cicrl_bench.xland.planner`; unsolvable draws are rejected and redrawn.
"""

from __future__ import annotations

from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from itertools import product
from types import MappingProxyType

import numpy as np

from .._checks import check_choice, show
from . import constants as C
from . import semantics as S
from .planner import plan
from .ruleset import OBJECT_COLORS, Ruleset


@dataclass(frozen=True)
class PresetConfig:
    """Generator parameters of one benchmark preset."""

    depth: int  #: number of rule levels in the main chain
    prune_prob: float  #: probability that an open slot of the chain is pruned (placed directly)
    num_distractor_rules: int  #: maximum number of distractor rules
    sample_distractor_rules: bool  #: draw the count uniformly in [0, max] (else always the max)
    num_distractor_objects: int  #: unrelated objects placed in the world


#: XLand-MiniGrid's benchmark settings (trivial/small/medium/high).
PRESETS = MappingProxyType(
    {
        "trivial": PresetConfig(0, 0.0, 0, False, 3),
        "small": PresetConfig(1, 0.3, 2, True, 2),
        "medium": PresetConfig(2, 0.1, 3, True, 2),
        "high": PresetConfig(3, 0.1, 4, True, 1),
    }
)
PRESET_BY_DEPTH = MappingProxyType({0: "trivial", 1: "small", 2: "medium", 3: "high"})

#: Draws before giving up on finding a solvable, non-excluded ruleset.
MAX_ATTEMPTS = 1000

_PICKABLE_KINDS = (C.BALL, C.SQUARE, C.PYRAMID, C.KEY, C.STAR, C.HEX)
# one-object goals/rules and the right-hand object of two-object ones must be pickable; the
# left-hand object of near-goals and tile-near rules may also be an (unpickable) goal tile
_HOLD = tuple(product(_PICKABLE_KINDS, OBJECT_COLORS))
_NEAR_LHS = tuple(product((*_PICKABLE_KINDS, C.GOAL), OBJECT_COLORS))
_NEAR_RHS = _HOLD
_PROD = (*_HOLD, S.FLOOR_PAIR)

# kinds in the order they are drawn (uniformly): hold, agent-near (any, up, down, left, right),
# tile-near (any, up, down, left, right)
_GOAL_KINDS = (
    C.GOAL_AGENT_HOLD,
    C.GOAL_AGENT_NEAR,
    C.GOAL_AGENT_NEAR_UP,
    C.GOAL_AGENT_NEAR_DOWN,
    C.GOAL_AGENT_NEAR_LEFT,
    C.GOAL_AGENT_NEAR_RIGHT,
    C.GOAL_TILE_NEAR,
    C.GOAL_TILE_NEAR_UP,
    C.GOAL_TILE_NEAR_DOWN,
    C.GOAL_TILE_NEAR_LEFT,
    C.GOAL_TILE_NEAR_RIGHT,
)
_RULE_KINDS = (
    C.RULE_AGENT_HOLD,
    C.RULE_AGENT_NEAR,
    C.RULE_AGENT_NEAR_UP,
    C.RULE_AGENT_NEAR_DOWN,
    C.RULE_AGENT_NEAR_LEFT,
    C.RULE_AGENT_NEAR_RIGHT,
    C.RULE_TILE_NEAR,
    C.RULE_TILE_NEAR_UP,
    C.RULE_TILE_NEAR_DOWN,
    C.RULE_TILE_NEAR_LEFT,
    C.RULE_TILE_NEAR_RIGHT,
)


class _Uniform:
    """Uniform floats from ``rng`` drawn in blocks (one numpy call serves many scalar draws)."""

    __slots__ = ("buf", "i", "rng")

    def __init__(self, rng: np.random.Generator):
        self.rng, self.buf, self.i = rng, rng.random(64).tolist(), 0

    def __call__(self) -> float:
        if self.i == len(self.buf):
            self.buf, self.i = self.rng.random(64).tolist(), 0
        self.i += 1
        return self.buf[self.i - 1]

    def index(self, n: int) -> int:
        return int(self() * n)

    def choice(self, items: tuple, exclude: AbstractSet[tuple[int, int]] = frozenset()) -> tuple[int, int]:
        """A uniform element of ``items`` not in ``exclude`` (by rejection)."""
        while True:
            x = items[int(self() * len(items))]
            if x not in exclude:
                return x


def _sample_goal(u: _Uniform) -> tuple[tuple[int, ...], tuple[tuple[int, int], ...]]:
    gid = _GOAL_KINDS[u.index(len(_GOAL_KINDS))]
    spec = S.GOALS[gid]
    if spec.category is S.GoalCategory.HOLD:
        a = u.choice(_HOLD)
        return (gid, *a, 0, 0), (a,)
    if spec.operands[1] is S.Operand.NONE:
        a = u.choice(_NEAR_LHS)
        return (gid, *a, 0, 0), (a,)
    a, b = u.choice(_NEAR_LHS), u.choice(_NEAR_RHS)
    return (gid, *a, *b), (a, b)


def _sample_rule(u: _Uniform, prod: tuple[int, int], used: set) -> tuple[tuple[int, ...], tuple[tuple[int, int], ...]]:
    rid = _RULE_KINDS[u.index(len(_RULE_KINDS))]
    if S.RULES[rid].operands[1] is S.Operand.NONE:
        a = u.choice(_HOLD, used)
        return (rid, *a, 0, 0, *prod), (a,)
    a, b = u.choice(_NEAR_LHS, used), u.choice(_NEAR_RHS, used)
    return (rid, *a, *b, *prod), (a, b)


def _candidate(cfg: PresetConfig, u: _Uniform) -> Ruleset:
    goal, goal_tiles = _sample_goal(u)
    used = set(goal_tiles)
    chain = list(goal_tiles)
    rules: list[tuple[int, ...]] = []
    init: list[tuple[int, int]] = []
    if cfg.depth == 0:
        init.extend(goal_tiles)
    for level in range(cfg.depth):
        nxt: list[tuple[int, int]] = []
        while chain:
            prod = chain.pop()
            if cfg.prune_prob > 0.0 and u() < cfg.prune_prob:
                init.append(prod)
                continue
            rule, inputs = _sample_rule(u, prod, used)
            used.update(inputs)
            nxt.extend(inputs)
            rules.append(rule)
            if level == cfg.depth - 1:
                init.extend(inputs)
        chain = nxt
    init.extend(u.choice(_NEAR_LHS, used) for _ in range(cfg.num_distractor_objects))
    n_distractors = cfg.num_distractor_rules
    if cfg.sample_distractor_rules:
        n_distractors = u.index(n_distractors + 1)
    for _ in range(n_distractors):
        rule, inputs = _sample_rule(u, u.choice(_PROD, used), set())
        rules.append(rule)
        init.extend(inputs)
    return Ruleset(goal=goal, rules=tuple(rules), init_tiles=tuple(init), depth=cfg.depth)


def preset_config(preset: str) -> PresetConfig:
    """The :class:`PresetConfig` of ``preset``; ``ValueError`` for an unknown name, ``TypeError`` for a non-string."""
    return PRESETS[check_choice("preset", preset, PRESETS)]


def sample_ruleset(
    rng: np.random.Generator, preset: str = "small", *, exclude: frozenset[int] = frozenset()
) -> Ruleset:
    """Draw a solvable ruleset of ``preset`` whose uid is not in ``exclude``.

    Deterministic in ``rng``'s state. Draws that are unsolvable or excluded are redrawn; after
    :data:`MAX_ATTEMPTS` draws a ``RuntimeError`` is raised.
    """
    cfg = preset_config(preset)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {show(rng)}")
    u = _Uniform(rng)
    for _ in range(MAX_ATTEMPTS):
        rs = _candidate(cfg, u)
        if exclude and rs.uid in exclude:
            continue
        if plan(rs) is not None:
            return rs
    raise RuntimeError(
        f"sample_ruleset: no solvable ruleset of preset {preset!r} outside the {len(exclude)} excluded uids "
        f"after {MAX_ATTEMPTS} draws"
    )
