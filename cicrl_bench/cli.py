"""The ``cicrl-bench`` command line: list, evaluate, report, render.

::

    cicrl-bench list
    cicrl-bench evaluate --env CICRL/XLand-NS-v0 --lifetimes 64 --env-kwargs '{"split": "test"}' --out r.json
    cicrl-bench report random.json oracle.json --out-dir plots/
    cicrl-bench render CICRL/XLand-ABLoop-v0 --seed 0 --episodes 4 --out lifetime.gif

``--agent`` is a built-in name (:data:`BUILTIN_AGENTS`: ``random``, ``oracle``, ``forgetful``,
``adaptive``, ``stale``) or ``module:factory``: the module is imported from the current directory
or the path, and the factory is called as ``factory(observation_space, action_space)`` with the
env's single-lifetime spaces and returns an agent (see :mod:`cicrl_bench.evaluation.agents`). With
``--workers W`` the agent is pickled into ``W`` worker processes, so it must then be picklable.

User errors (a bad argument, an unknown id, a results file that is not one, an output path that
cannot be written, a full disk) print one line naming the argument or path and exit with status 2.
Output paths are checked before any work starts.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import importlib
import importlib.util
import inspect
import json
import math
import os
import pickle
import sys
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from . import __version__, schedules
from .animation import MAX_FPS, MIN_FPS
from .compare import Comparison, compare, explain_scores
from .evaluation import EvaluationResult, evaluate
from .evaluation.result import ResultError

NAMESPACE = "CICRL/"


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


@dataclass(frozen=True)
class BuiltinAgent:
    """A named agent of ``--agent``: ``target`` is ``module:Class``, imported only when chosen."""

    target: str
    summary: str
    xland_only: bool = True
    takes_action_space: bool = False


#: The agents ``--agent NAME`` knows. Scripted XLand agents have no-argument constructors.
BUILTIN_AGENTS: dict[str, BuiltinAgent] = {
    "random": BuiltinAgent(
        "cicrl_bench.evaluation.agents:RandomAgent", "uniform random actions (the floor)", False, True
    ),
    "oracle": BuiltinAgent(
        "cicrl_bench.xland.oracle:OracleAgent", "reads the hidden ruleset and plans to the goal (the ceiling)"
    ),
    "forgetful": BuiltinAgent(
        "cicrl_bench.xland.incontext:ForgetfulAgent", "scripted: forgets its context at every inner episode"
    ),
    "adaptive": BuiltinAgent(
        "cicrl_bench.xland.incontext:AdaptiveAgent", "scripted: learns the rules in context and detects change"
    ),
    "stale": BuiltinAgent("cicrl_bench.xland.incontext:StaleAgent", "scripted: trusts what it learned first, forever"),
}

#: What a lifetime env's ``split`` means for the metrics, by split name.
SPLIT_MEANINGS = {
    "train": "procedural dynamics, fresh in every phase: a switch meets dynamics no lifetime has seen, "
    "so Δ_Switch is 0 by construction; evaluate on split='test' to measure it",
    "test": "the shipped held-out set, whose dynamics recur across lifetimes: R_ZS pools their first "
    "encounters and Δ_Switch measures the agent",
}


# -- argument types --------------------------------------------------------------------------------
def _json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, RecursionError, ValueError) as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def _int_at_least(minimum: int):
    """An argparse type: an int ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an int: {text[:40]!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


def _float_between(low: float, high: float, *, open_low: bool = False, open_high: bool = False):
    """An argparse type: a finite float in ``[low, high]`` (open ends as asked)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None
        below = value <= low if open_low else value < low
        above = value >= high if open_high else value > high
        if math.isnan(value) or below or above:
            lo, hi = "(" if open_low else "[", ")" if open_high else "]"
            raise argparse.ArgumentTypeError(f"must lie in {lo}{low:g}, {high:g}{hi}, got {text[:40]}")
        return value

    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


# -- env ids and agents ----------------------------------------------------------------------------
def _check_env_id(env_id: str) -> None:
    """Raise :class:`CLIError` unless ``env_id`` (or ``module:ID``, importing ``module``) is known."""
    module_name, _, name = env_id.rpartition(":")
    if module_name:
        try:
            _import(module_name)
        except ImportError as exc:
            raise CLIError(f"env id {env_id!r}: cannot import module {module_name!r} ({exc})") from None
    try:
        gym.spec(name)
    except gym.error.Error as exc:
        known = ", ".join(k for k in gym.registry if k.startswith(NAMESPACE))
        raise CLIError(f"unknown env id {env_id!r} ({exc}); known ids: {known}") from None


def _import(module_name: str) -> Any:
    """Import ``module_name``, finding modules in the current directory as ``python -m`` would."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)  # kept: worker processes inherit the path to unpickle the agent
    return importlib.import_module(module_name)


def _probe(env_id: str, env_kwargs: dict[str, Any]) -> tuple[Any, Any, bool]:
    """``(observation_space, action_space, is_xland)`` of one env of ``env_id``."""
    env = gym.make(env_id, **env_kwargs)
    try:
        from .xland.env import XLandEnv

        return env.observation_space, env.action_space, isinstance(env.unwrapped, XLandEnv)
    finally:
        env.close()


def _load_target(target: str, what: str) -> Any:
    module_name, _, attr = target.partition(":")
    try:
        obj: Any = _import(module_name)
    except ImportError as exc:
        raise CLIError(f"{what}: cannot import module {module_name!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise CLIError(f"{what}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise CLIError(f"{what}: {attr!r} is not callable")
    return obj


def make_agent(spec: str, env_id: str, env_kwargs: dict[str, Any]) -> Any:
    """The agent named by an ``--agent`` value: a :data:`BUILTIN_AGENTS` name or ``module:factory``."""
    if spec in BUILTIN_AGENTS:
        entry = BUILTIN_AGENTS[spec]
        observation_space, action_space, is_xland = _probe(env_id, env_kwargs)
        if entry.xland_only and not is_xland:
            raise CLIError(
                f"--agent {spec} plays XLand envs only and cannot play {env_id!r}, which is not an XLand env"
            )
        module_name = entry.target.partition(":")[0]
        try:
            importlib.import_module(module_name)
        except ImportError as exc:
            raise CLIError(
                f"--agent {spec} needs {module_name}, which this installation lacks ({exc}); "
                f"upgrade cicrl-bench or pick another agent"
            ) from None
        cls = _load_target(entry.target, f"--agent {spec}")
        return cls(action_space) if entry.takes_action_space else cls()
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        names = ", ".join(repr(n) for n in BUILTIN_AGENTS)
        raise CLIError(f"--agent must be one of {names} or 'module:factory', got {spec!r}")
    factory = _load_target(spec, f"--agent {spec}")
    observation_space, action_space, _ = _probe(env_id, env_kwargs)
    try:
        inspect.signature(factory).bind(observation_space, action_space)
    except TypeError as exc:
        raise CLIError(f"--agent {spec}: the factory must accept (observation_space, action_space): {exc}") from None
    except ValueError:  # no signature to inspect (a builtin): just call it
        pass
    try:
        agent = factory(observation_space, action_space)
    except Exception as exc:
        raise CLIError(f"--agent {spec}: the factory raised {type(exc).__name__}: {exc}") from None
    if not callable(getattr(agent, "act", None)):
        raise CLIError(f"--agent {spec}: the factory returned {agent!r}, which has no act(observations) method")
    return agent


# -- output paths ----------------------------------------------------------------------------------
def check_output_file(path: str | Path, option: str) -> Path:
    """Make sure ``path`` can be written now (before the work that fills it); ``CLIError`` if not.

    Opening it for appending proves the folder exists and is writable; a file this check created
    is removed again.
    """
    path = Path(path)
    if path.is_dir():
        raise CLIError(f"{option} {path}: is a directory")
    existed = path.exists()
    try:
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise CLIError(f"{option} {path}: cannot write ({exc.strerror or exc})") from None
    if not existed:
        with contextlib.suppress(OSError):
            path.unlink()
    return path


def check_output_dir(path: str | Path, option: str) -> Path:
    """Create ``path`` if needed and make sure files can be written in it; ``CLIError`` if not."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".cicrl-bench-{uuid.uuid4().hex}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise CLIError(f"{option} {path}: cannot write files there ({exc.strerror or exc})") from None
    return path


# -- commands ------------------------------------------------------------------------------------
def _cmd_list(args: argparse.Namespace) -> int:
    print("Environments:")
    for env_id in sorted(k for k in gym.registry if k.startswith(NAMESPACE)):
        spec = gym.spec(env_id)
        entry = spec.entry_point if isinstance(spec.entry_point, str) else getattr(spec.entry_point, "__module__", "")
        domain = entry.split(":")[0].split(".")[1] if entry.startswith("cicrl_bench.") else entry
        schedule = spec.kwargs.get("schedule", "-")
        vector = "  (native vector env)" if spec.vector_entry_point else ""
        print(f"  {env_id:<28} domain={domain:<8} schedule={schedule}{vector}")
    print("Schedules:")
    print("  " + ", ".join(schedules.SCHEDULE_NAMES))
    print("Agents (--agent NAME, or module:factory):")
    for name, entry in BUILTIN_AGENTS.items():
        where = "XLand only" if entry.xland_only else "any env"
        print(f"  {name:<10} {entry.summary} ({where})")
    try:
        from .resources import levels_dir

        root = levels_dir()
    except (ImportError, FileNotFoundError) as exc:
        print(f"Levels: unavailable ({exc})")
        return 0
    print(f"Levels ({root}):")
    files = sorted(p for p in root.rglob("*") if p.is_file())
    for path in files:
        print(f"  {path.relative_to(root).as_posix()}")
    if not files:
        print("  (none)")
    return 0


def split_of(env_id: str, env_kwargs: dict[str, Any]) -> str | None:
    """The ``split`` a run used: from ``env_kwargs``, the id's registered kwargs or the entry point's
    default (``None`` for envs without one)."""
    if "split" in env_kwargs:
        return str(env_kwargs["split"])
    try:
        spec = gym.spec(env_id.rpartition(":")[2])
    except gym.error.Error:
        return None
    if "split" in spec.kwargs:
        return str(spec.kwargs["split"])
    try:
        creator: Any = (
            gym.envs.registration.load_env_creator(spec.entry_point)
            if isinstance(spec.entry_point, str)
            else spec.entry_point
        )
        default = inspect.signature(creator).parameters["split"].default
    except (KeyError, TypeError, ValueError, ImportError, AttributeError):
        return None
    return None if default is inspect.Parameter.empty else str(default)


def _print_comparison(comparison: Comparison) -> None:
    print(comparison.table())
    print()
    print("What the scores mean:")
    print(explain_scores())


def _cmd_evaluate(args: argparse.Namespace) -> int:
    _check_env_id(args.env)
    out = check_output_file(args.out, "--out")
    agent = make_agent(args.agent, args.env, args.env_kwargs)
    extra = {"label": args.label} if args.label else None
    kwargs = dict(
        num_lifetimes=args.lifetimes,
        seed=args.seed,
        env_kwargs=args.env_kwargs,
        num_envs=args.num_envs,
        metadata=extra,
        progress=not args.quiet,
    )
    if args.workers:
        with cf.ProcessPoolExecutor(max_workers=args.workers) as pool:
            result = evaluate(agent, args.env, executor=pool, shards=min(args.workers, args.lifetimes), **kwargs)
    else:
        result = evaluate(agent, args.env, **kwargs)
    result.save(out)
    split = split_of(args.env, args.env_kwargs)
    print(f"{args.env}: {result.num_lifetimes} lifetimes x {result.episodes} episodes, agent {result.label}")
    if split is not None:
        print(f"split {split!r}: {SPLIT_MEANINGS.get(split, 'a split this version does not describe')}")
    print()
    _print_comparison(
        compare([result], n_boot=args.n_boot, confidence=args.confidence, seed=args.ci_seed, curves=False)
    )
    print(f"\nwrote {out}")
    return 0


def _parse_inputs(items: Sequence[str]) -> list[tuple[str | None, Path]]:
    """``FILE`` or ``LABEL=FILE`` arguments (a name with ``=`` that is an existing file is a file)."""
    out: list[tuple[str | None, Path]] = []
    for item in items:
        label, sep, rest = item.partition("=")
        if sep and label and rest and not Path(item).exists():
            out.append((label, Path(rest)))
        else:
            out.append((None, Path(item)))
    return out


def _cmd_report(args: argparse.Namespace) -> int:
    inputs = _parse_inputs(args.results)
    for _, path in inputs:
        if path.is_dir():
            raise CLIError(f"{path}: is a directory, not a results file")
    paths = None
    plots = not args.no_plots
    if plots and importlib.util.find_spec("matplotlib") is None:
        print("cicrl-bench report: no plots (they need matplotlib: pip install 'cicrl-bench[plot]')", file=sys.stderr)
        plots = False
    if plots:
        from .report import report_paths

        out_dir = check_output_dir(args.out_dir or inputs[0][1].parent, "--out-dir")
        paths = report_paths([p for _, p in inputs], out_dir)
    groups: dict[str, list[EvaluationResult]] = {}
    for label, path in inputs:
        result = EvaluationResult.load(path)
        groups.setdefault(label or result.label, []).append(result)
    comparison = compare(
        groups,
        aggregate=args.aggregate,
        baseline=args.baseline,
        n_boot=args.n_boot,
        confidence=args.confidence,
        seed=args.ci_seed,
        curves=paths is not None,
        progress=not args.quiet,
    )
    _print_comparison(comparison)
    if paths is not None:
        from .report import write_report

        for written in write_report(comparison, paths):
            print(f"wrote {written}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from .animation import render_lifetime_gif

    _check_env_id(args.env)
    out = check_output_file(args.out, "--out")
    agent = make_agent(args.agent, args.env, args.env_kwargs)
    path = render_lifetime_gif(
        args.env,
        out,
        seed=args.seed,
        agent=agent,
        episodes=args.episodes,
        env_kwargs=args.env_kwargs,
        fps=args.fps,
        progress=not args.quiet,
    )
    print(f"wrote {path}")
    return 0


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in every option's help; descriptions and examples printed as written."""


def _examples(*lines: str) -> str:
    return "example:\n" + "\n".join(f"  {line}" for line in lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cicrl-bench",
        description="Continual in-context RL benchmark: evaluate agents on lifetimes whose dynamics change "
        "unannounced, score them with the CICRL metrics, compare them.",
        formatter_class=_Formatter,
        epilog=_examples(
            'cicrl-bench evaluate --env CICRL/XLand-NS-v0 --lifetimes 64 --env-kwargs \'{"split": "test"}\' \\',
            "    --out random.json",
            "cicrl-bench report random.json oracle.json",
        ),
    )
    parser.add_argument("--version", action="version", version=f"cicrl-bench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{list,evaluate,report,render}")

    p = sub.add_parser(
        "list",
        help="list env ids, schedules, built-in agents and shipped levels",
        formatter_class=_Formatter,
        epilog=_examples("cicrl-bench list"),
    )
    p.set_defaults(run=_cmd_list)

    agent_help = f"{' | '.join(BUILTIN_AGENTS)} | module:factory (factory(observation_space, action_space) -> agent)"
    p = sub.add_parser(
        "evaluate",
        help="evaluate an agent over many lifetimes, print the metrics with CIs, save the results",
        description="Run an agent over --lifetimes lifetimes (lifetime k reset with seed + k), print the metrics "
        "with bootstrap CIs and what they mean, and save the results file (docs/results-format.md).",
        formatter_class=_Formatter,
        epilog=_examples(
            "cicrl-bench evaluate --agent oracle --env CICRL/XLand-NS-v0 --lifetimes 64 \\",
            '    --env-kwargs \'{"split": "test", "preset": "small"}\' --out oracle.json',
        ),
    )
    p.add_argument("--agent", default="random", help=agent_help)
    p.add_argument("--env", required=True, help="env id, e.g. CICRL/XLand-NS-v0 (see 'cicrl-bench list')")
    p.add_argument("--lifetimes", type=_positive_int, required=True, help="number of lifetimes")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="lifetime k is reset with seed + k")
    p.add_argument(
        "--num-envs",
        type=_positive_int,
        default=None,
        help="lifetimes run at once per vector env; never changes the result (default: all of a shard's "
        "lifetimes for native vector envs, up to 4096; 32 otherwise)",
    )
    p.add_argument("--workers", type=_positive_int, default=None, help="shard over this many processes")
    p.add_argument("--env-kwargs", type=_json_object, default={}, help='JSON object, e.g. \'{"split": "test"}\'')
    p.add_argument(
        "--label", default=None, help="label stored in the results; 'report' groups by it (default: agent name)"
    )
    p.add_argument("--out", required=True, help="results JSON to write (checked before the run)")
    p.add_argument("--n-boot", type=_positive_int, default=1000, help="bootstrap replicates of the printed CIs")
    p.add_argument(
        "--confidence", type=_float_between(0, 1, open_low=True, open_high=True), default=0.95, help="CI level"
    )
    p.add_argument("--ci-seed", type=_non_negative_int, default=0, help="seed of the bootstrap")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_cmd_evaluate)

    p = sub.add_parser(
        "report",
        help="compare results files: aggregates, stratified bootstrap CIs, paired differences, PNG plots",
        description="Load one or more results files, group them by label (LABEL=FILE, else the label or agent "
        "name stored in each; several files of a group are its training runs), and print per group every score "
        "with its stratified bootstrap CI, and per group against the baseline the paired difference and the "
        "probability of improvement (rliable's estimators). Writes the adaptation curve and the within-phase "
        "Δ_t as PNGs named after the inputs.",
        formatter_class=_Formatter,
        epilog=_examples(
            "cicrl-bench report random.json oracle.json",
            "cicrl-bench report lstm=runs/lstm_s0.json lstm=runs/lstm_s1.json gru=runs/gru_s0.json --out-dir plots/",
        ),
    )
    p.add_argument("results", nargs="+", help="results JSON files written by 'evaluate', each FILE or LABEL=FILE")
    p.add_argument("--out-dir", default=None, help="where to write the PNGs (default: beside the first results file)")
    p.add_argument("--no-plots", action="store_true", help="print the table only")
    p.add_argument("--baseline", default=None, help="group the others are compared with (default: the first)")
    p.add_argument("--aggregate", choices=("iqm", "mean", "median"), default="iqm", help="aggregate over runs × tasks")
    p.add_argument("--n-boot", type=_positive_int, default=2000, help="bootstrap replicates")
    p.add_argument(
        "--confidence", type=_float_between(0, 1, open_low=True, open_high=True), default=0.95, help="CI level"
    )
    p.add_argument("--ci-seed", type=_non_negative_int, default=0, help="seed of the bootstrap")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_cmd_report)

    p = sub.add_parser(
        "render",
        help="animated GIF of one lifetime",
        formatter_class=_Formatter,
        epilog=_examples("cicrl-bench render CICRL/XLand-ABLoop-v0 --seed 0 --episodes 4 --out lifetime.gif"),
    )
    p.add_argument("env", help="env id")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="seed of the lifetime")
    p.add_argument("--out", required=True, help="GIF to write (checked before recording)")
    p.add_argument(
        "--episodes", type=_positive_int, default=None, help="stop after this many inner episodes (default: all)"
    )
    p.add_argument("--agent", default="random", help=agent_help)
    p.add_argument("--env-kwargs", type=_json_object, default={}, help="JSON object of env kwargs")
    p.add_argument(
        "--fps",
        type=_float_between(MIN_FPS, MAX_FPS),
        default=None,
        help=f"frames per second, {MIN_FPS:g} to {MAX_FPS:g} (default: the env's render_fps)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_cmd_render)
    return parser


def _os_error_text(exc: OSError) -> str:
    if exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except OSError as exc:
        print(f"cicrl-bench {args.command}: error: {_os_error_text(exc)}", file=sys.stderr)
        return 2
    except (
        CLIError,
        ResultError,
        ValueError,
        TypeError,
        ImportError,
        gym.error.Error,
        pickle.PicklingError,
    ) as exc:
        print(f"cicrl-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cicrl-bench {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
