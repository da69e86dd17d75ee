"""XLand-NS: XLand-MiniGrid-style rule-based grid worlds whose ruleset changes within a lifetime.

The envs (:class:`XLandEnv`, natively batched :class:`XLandVectorEnv`), the domain they drive
(:class:`XLandSource` for rulesets and spaces, :class:`XLandWorld` for one world), the privileged
:class:`OracleAgent`, the scripted in-context calibration agents (:class:`ForgetfulAgent`,
:class:`AdaptiveAgent`, :class:`StaleAgent`: they learn the ruleset from what they observe), and
the tasks: :class:`Ruleset`, :func:`sample_ruleset` (procedural training
rulesets) and :func:`load_test_split` (the shipped test rulesets).

Modules: ``constants`` (the integer encoding), ``layouts`` (room grids), ``engine`` (batched numpy
worlds), ``scalar`` (one world in plain Python), ``render`` (images and text), ``world`` (the
domain), ``vector`` (natively batched lifetimes), ``ruleset`` / ``generator`` / ``splits`` (tasks),
``planner`` / ``oracle`` (a solver that reads the hidden ruleset), ``incontext`` (agents that infer
it), ``env``.
"""

from .env import XLandEnv
from .generator import sample_ruleset
from .incontext import AdaptiveAgent, ForgetfulAgent, StaleAgent
from .oracle import OracleAgent
from .ruleset import Ruleset
from .splits import load_test_split
from .vector import XLandVectorEnv
from .world import XLandSource, XLandWorld

__all__ = [
    "AdaptiveAgent",
    "ForgetfulAgent",
    "OracleAgent",
    "Ruleset",
    "StaleAgent",
    "XLandEnv",
    "XLandSource",
    "XLandVectorEnv",
    "XLandWorld",
    "load_test_split",
    "sample_ruleset",
]
