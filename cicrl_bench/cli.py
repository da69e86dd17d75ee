"""The ``cicrl-bench`` command line: list, evaluate, report, render.

::

    cicrl-bench list
    cicrl-bench evaluate --agent random --env CICRL/XLand-NS-v0 --lifetimes 64 --seed 0 --out r.json
    cicrl-bench report r.json --out-dir plots/
    cicrl-bench render CICRL/XLand-ABLoop-v0 --seed 0 --episodes 4 --out lifetime.gif

``--agent`` is ``random``, ``oracle`` (the privileged XLand oracle) or ``module:factory``: the
factory is called as ``factory(observation_space, action_space)`` with the env's single-lifetime
spaces and returns an agent (see :mod:`cicrl_bench.evaluation.agents`). With ``--workers W`` the
agent is pickled into ``W`` worker processes, so a factory's agent must then be picklable.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import importlib
import json
import pickle
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from . import schedules
from .evaluation import EvaluationResult, RandomAgent, evaluate
from .metrics import bootstrap_ci

NAMESPACE = "CICRL/"


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


def _json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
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
            raise argparse.ArgumentTypeError(f"not an int: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


def _check_env_id(env_id: str) -> None:
    """Raise :class:`CLIError` unless ``env_id`` (or ``module:ID``, importing ``module``) is known."""
    module_name, _, name = env_id.rpartition(":")
    if module_name:
        try:
            importlib.import_module(module_name)
        except ImportError as exc:
            raise CLIError(f"env id {env_id!r}: cannot import module {module_name!r} ({exc})") from None
    try:
        gym.spec(name)
    except gym.error.Error as exc:
        known = ", ".join(k for k in gym.registry if k.startswith(NAMESPACE))
        raise CLIError(f"unknown env id {env_id!r} ({exc}); known ids: {known}") from None


def _spaces(env_id: str, env_kwargs: dict[str, Any]):
    env = gym.make(env_id, **env_kwargs)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def make_agent(spec: str, env_id: str, env_kwargs: dict[str, Any]) -> Any:
    """The agent named by an ``--agent`` value (``random``, ``oracle`` or ``module:factory``)."""
    if spec == "random":
        return RandomAgent(_spaces(env_id, env_kwargs)[1])
    if spec == "oracle":
        try:
            from .xland.env import XLandEnv
            from .xland.oracle import OracleAgent
        except ImportError as exc:
            raise CLIError(f"the oracle agent is unavailable: {exc}") from None
        env = gym.make(env_id, **env_kwargs)
        try:
            is_xland = isinstance(env.unwrapped, XLandEnv)
        finally:
            env.close()
        if not is_xland:
            raise CLIError(f"--agent oracle reads XLand rulesets and cannot play {env_id!r}, which is not an XLand env")
        return OracleAgent()
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise CLIError(f"--agent must be 'random', 'oracle' or 'module:factory', got {spec!r}")
    try:
        target: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise CLIError(f"--agent {spec}: cannot import module {module_name!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(target, part):
            raise CLIError(f"--agent {spec}: module {module_name!r} has no attribute {attr!r}")
        target = getattr(target, part)
    if not callable(target):
        raise CLIError(f"--agent {spec}: {attr!r} is not callable")
    agent = target(*_spaces(env_id, env_kwargs))
    if not callable(getattr(agent, "act", None)):
        raise CLIError(f"--agent {spec}: the factory returned {agent!r}, which has no act(observations) method")
    return agent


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


def _cmd_evaluate(args: argparse.Namespace) -> int:
    _check_env_id(args.env)
    agent = make_agent(args.agent, args.env, args.env_kwargs)
    kwargs = dict(num_lifetimes=args.lifetimes, seed=args.seed, env_kwargs=args.env_kwargs, num_envs=args.num_envs)
    if args.workers:
        with cf.ProcessPoolExecutor(max_workers=args.workers) as pool:
            result = evaluate(
                agent,
                args.env,
                executor=pool,
                shards=min(args.workers, args.lifetimes),
                progress=not args.quiet,
                **kwargs,
            )
    else:
        result = evaluate(agent, args.env, progress=not args.quiet, **kwargs)
    out = result.save(args.out)
    print(
        f"{args.env}: {result.num_lifetimes} lifetimes x {result.episodes} episodes, agent {result.metadata['agent']}"
    )
    print(result.table())
    print(f"wrote {out}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import write_report

    result = EvaluationResult.load(args.results)
    ci = bootstrap_ci(
        result.returns, result.dynamics, n_boot=args.n_boot, confidence=args.confidence, seed=args.ci_seed
    )
    meta = result.metadata
    shape = f"{result.num_lifetimes} lifetimes x {result.episodes} episodes"
    print(f"{meta.get('env_id')}: {shape}, agent {meta.get('agent')}")
    print(f"metric        value    {100 * args.confidence:g}% bootstrap CI over lifetimes")
    print(result.table(ci))
    out_dir = Path(args.out_dir) if args.out_dir else Path(args.results).parent
    for path in write_report(result, out_dir):
        print(f"wrote {path}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from .animation import render_lifetime_gif

    _check_env_id(args.env)
    agent = make_agent(args.agent, args.env, args.env_kwargs)
    path = render_lifetime_gif(
        args.env,
        args.out,
        seed=args.seed,
        agent=agent,
        episodes=args.episodes,
        env_kwargs=args.env_kwargs,
        fps=args.fps,
    )
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cicrl-bench", description="Continual in-context RL benchmark.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("list", help="list env ids, schedules and shipped levels")
    p.set_defaults(run=_cmd_list)

    agent_help = "random | oracle | module:factory (factory(observation_space, action_space) -> agent)"
    p = sub.add_parser("evaluate", help="evaluate an agent over many lifetimes and save the results")
    p.add_argument("--agent", default="random", help=agent_help)
    p.add_argument("--env", required=True, help="env id, e.g. CICRL/XLand-NS-v0")
    p.add_argument("--lifetimes", type=_positive_int, required=True, help="number of lifetimes")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="lifetime k is reset with seed + k")
    p.add_argument("--num-envs", type=_positive_int, default=None, help="lifetimes run at once per vector env")
    p.add_argument("--workers", type=_positive_int, default=None, help="shard over this many processes")
    p.add_argument("--env-kwargs", type=_json_object, default={}, help="JSON object, e.g. '{\"episodes\": 10}'")
    p.add_argument("--out", required=True, help="results JSON to write")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_evaluate)

    p = sub.add_parser("report", help="metrics with bootstrap CIs and PNG plots of a results file")
    p.add_argument("results", help="results JSON written by 'evaluate'")
    p.add_argument("--out-dir", default=None, help="where to write the PNGs (default: beside the results)")
    p.add_argument("--n-boot", type=_positive_int, default=1000, help="bootstrap replicates")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence level of the intervals")
    p.add_argument("--ci-seed", type=_non_negative_int, default=0, help="seed of the bootstrap")
    p.set_defaults(run=_cmd_report)

    p = sub.add_parser("render", help="animated GIF of one lifetime")
    p.add_argument("env", help="env id")
    p.add_argument("--seed", type=_non_negative_int, default=0)
    p.add_argument("--out", required=True, help="GIF to write")
    p.add_argument("--episodes", type=_positive_int, default=None, help="stop after this many inner episodes")
    p.add_argument("--agent", default="random", help=agent_help)
    p.add_argument("--env-kwargs", type=_json_object, default={}, help="JSON object of env kwargs")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default: the env's)")
    p.set_defaults(run=_cmd_render)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (
        CLIError,
        ValueError,
        TypeError,
        FileNotFoundError,
        ImportError,
        gym.error.Error,
        pickle.PicklingError,
    ) as exc:
        print(f"cicrl-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
