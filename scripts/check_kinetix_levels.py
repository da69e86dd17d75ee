"""Check Kinetix-NS test levels: solvable under every served physics, physics-sensitive, not won by chance.

One level while designing it (prints the report, exit status 0 if it passes, 1 if not)::

    python scripts/check_kinetix_levels.py --level path/to/level.json [--draws 10] [--write]

Every shipped level, writing the records, the per-level table and the baselines::

    python scripts/check_kinetix_levels.py --all --write --workers 2 --baselines

The table (and baselines) from the stored records, without rerunning the checks::

    python scripts/check_kinetix_levels.py --table --baselines

Criteria, thresholds and the record format: :mod:`cicrl_bench.kinetix.validity`. ``--write``
stores each level's record in ``levels/kinetix/validation/<name>.json`` (a rerun tries the
recorded plans first, so it mostly replays). ``--all`` also writes the Markdown table to
``levels/kinetix/VALIDATION.md``; ``--baselines`` adds the Kinetix baselines (random, fixed-best
and solver agents through :func:`cicrl_bench.evaluate` on ``CICRL/Kinetix-NS-v0``,
``split="test"``, ``--lifetimes`` lifetimes (default 256), seed 0). ``--png DIR`` saves each level's first frame;
``--records DIR`` reads and writes the records in another folder (for quick ``--draws``
iterations while designing).
Run it from the checkout root (``PYTHONPATH=.`` when the package is not installed).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from cicrl_bench.kinetix.level import load
from cicrl_bench.kinetix.profile_set import TEST_PHYSICS_VERSION
from cicrl_bench.kinetix.validity import (
    MAX_RANDOM,
    MIN_GAP,
    MIN_SERVED,
    LevelCheck,
    check_level,
    load_record,
    record_path,
)

ROOT = Path(__file__).resolve().parents[1]
LEVEL_DIR = ROOT / "levels" / "kinetix"
TABLE = LEVEL_DIR / "VALIDATION.md"


def pct(wins: int, total: int) -> str:
    return f"{100.0 * wins / total:.0f}%" if total else "n/a"


def report(check: LevelCheck) -> str:
    """The human-readable report of one level."""
    lv = check.level
    n = len(check.served)
    reasons = Counter(line.split(":")[0] for broken in check.rejected.values() for line in broken)
    rejected = ", ".join(f"{rule} ×{k}" for rule, k in reasons.most_common()) or "none"
    solved = sum(check.solutions.get(f"profile:{i}") is not None for i in check.served)
    fixed = sum(check.fixed_wins.values())
    r = check.random
    regimes = "  ".join(f"r{k}: {s}/{t}" for k, (s, t) in enumerate(check.regimes()))
    lines = [
        f"{lv.name} ({lv.size}, {lv.category or 'no category'}): {check.seconds:.0f} s, {check.rollouts} episodes",
        f"  served profiles     {n} of the shipped test physics v{TEST_PHYSICS_VERSION} (need {MIN_SERVED})",
        f"  rejected by rules   {len(check.rejected)}: {rejected}",
        f"  solver under NS     {solved}/{n} ({pct(solved, n)})",
        f"  fixed-best          {fixed}/{n} ({pct(fixed, n)}) over a pool of {check.pool_size} plans",
        f"  gap                 {100 * check.gap:.0f} points (need {100 * MIN_GAP:.0f})",
        f"  random i.i.d.       nominal {r['iid/nominal'][0]}/{r['iid/nominal'][1]}, "
        f"NS {r['iid/served'][0]}/{r['iid/served'][1]} (at most {MAX_RANDOM:.0%})",
        f"  random piecewise    nominal {r['piecewise/nominal'][0]}/{r['piecewise/nominal'][1]}, "
        f"NS {r['piecewise/served'][0]}/{r['piecewise/served'][1]}",
        f"  do-nothing wins     {len(check.do_nothing_wins)} (must be 0)",
        f"  drift regimes       {regimes}",
        f"  drift violations    {len(check.drift_violations)} α values break a rule",
    ]
    failures = check.failures()
    lines.append("  PASS" if not failures else "  FAIL: " + "; ".join(failures))
    return "\n".join(lines)


def table(summaries: dict[str, dict]) -> str:
    """The published per-level Markdown table, from each level's summary (:meth:`LevelCheck.summary`)."""
    head = (
        "| level | size | category | served | solver % (NS) | fixed-best % | gap | random % i.i.d. nominal / NS "
        "| random % piecewise nominal / NS | do-nothing | drift regimes solved | pass |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for name, s in sorted(summaries.items(), key=lambda kv: ("SML".index(kv[1]["size"]), kv[0])):
        r = s["random"]
        regimes = sum(solved == total and total > 0 for solved, total in s["drift_regimes"])
        total = sum(t > 0 for _, t in s["drift_regimes"])
        rows.append(
            f"| {name} | {s['size']} | {s['category'] or ''} | {s['served']} "
            f"| {100 * s['solver']:.0f} | {100 * s['fixed_best']:.0f} | {100 * s['gap']:.0f} "
            f"| {pct(*r['iid/nominal'])} / {pct(*r['iid/served'])} "
            f"| {pct(*r['piecewise/nominal'])} / {pct(*r['piecewise/served'])} "
            f"| {s['do_nothing_wins']} | {regimes}/{total} | {'yes' if s['passed'] else 'no'} |"
        )
    return head + "\n".join(rows) + "\n"


def recorded_summaries(paths: list[Path]) -> dict[str, dict]:
    """Each level's summary from its stored record; refuses a missing or stale record."""
    out = {}
    for path in paths:
        level = load(path)
        record = load_record(level.name)
        problem = "no record" if record is None else record.stale(level)
        if problem or record is None:
            raise SystemExit(f"{path}: {problem}; run --level {path} --write first")
        out[level.name] = record.summary
    return out


def baselines(lifetimes: int, seed: int = 0) -> str:
    """The Kinetix baselines row (random, fixed-best, solver) on the test split, as Markdown."""
    import gymnasium as gym

    import cicrl_bench
    from cicrl_bench.kinetix.agents import FixedBestAgent, SolverAgent
    from cicrl_bench.metrics import bootstrap_ci

    env_id = "CICRL/Kinetix-NS-v0"
    kwargs = {"split": "test", "obs_mode": "symbolic"}
    space = gym.make(env_id, **kwargs).action_space
    rows = []
    for agent in (cicrl_bench.RandomAgent(space), FixedBestAgent(), SolverAgent()):
        result = cicrl_bench.evaluate(agent, env_id, num_lifetimes=lifetimes, seed=seed, env_kwargs=kwargs)
        ci = bootstrap_ci(result.returns, result.dynamics, seed=seed)
        m = result.metrics
        cells = " | ".join(
            f"{m[k]:+.3f} [{ci[k][0]:+.3f}, {ci[k][1]:+.3f}]"
            for k in ("zs_return", "seq_return", "delta_in_context", "delta_switch", "delta_adapt")
        )
        rows.append(f"| {agent.name} | {result.successes.mean():.3f} | {cells} |")
        print(rows[-1], flush=True)
    return (
        f'\n## Baselines\n\n`{env_id}`, `split="test"` (symbolic observations; these agents do not read them), '
        f"{lifetimes} lifetimes × 25 episodes, seed {seed}; 95% bootstrap CIs over lifetimes.\n\n"
        "| agent | success | ZS-Return | Seq-Return | Δ_In-Context | Δ_Switch | Δ_Adapt |\n"
        "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )


def run_one(
    path: Path, draws: int | None, budget: int, seed: int, write: bool, quiet: bool, records: Path | None
) -> LevelCheck:
    level = load(path)
    where = record_path(level.name) if records is None else records / f"{level.name}.json"
    record = load_record(level.name, where)
    progress = None if quiet else (lambda line: print("  ..", line, file=sys.stderr, flush=True))
    check = check_level(level, draws=draws, budget=budget, seed=seed, record=record, progress=progress)
    if write:
        if draws is not None and records is None:
            raise SystemExit("--write with --draws needs --records DIR (the shipped records hold full checks only)")
        where.parent.mkdir(parents=True, exist_ok=True)
        where.write_text(check.to_record().dumps(), encoding="utf-8")
    return check


def save_first_frames(paths: list[Path], out_dir: Path) -> None:
    from PIL import Image

    from cicrl_bench.kinetix.physics import PhysicsProfile
    from cicrl_bench.kinetix.render import PixelRenderer
    from cicrl_bench.kinetix.simulator import Simulation

    out_dir.mkdir(parents=True, exist_ok=True)
    for path in paths:
        level = load(path)
        sim = Simulation(level, PhysicsProfile(level.physics))
        Image.fromarray(PixelRenderer(sim, 256).pixels()).save(out_dir / f"{level.name}.png")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--level", type=Path, action="append", help="a level file (repeatable)")
    which.add_argument("--all", action="store_true", help="every level in levels/kinetix")
    which.add_argument("--table", action="store_true", help="write VALIDATION.md from the stored records (no rerun)")
    parser.add_argument("--draws", type=int, default=None, help="check only the first N served profiles (quick)")
    parser.add_argument("--budget", type=int, default=3000, help="solver episodes per physics (default 3000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1, help="levels checked in parallel processes")
    parser.add_argument("--write", action="store_true", help="store the records (and, with --all, the table)")
    parser.add_argument("--baselines", action="store_true", help="also evaluate the Kinetix baselines (with --all)")
    parser.add_argument("--lifetimes", type=int, default=256, help="test lifetimes of the baselines (default 256)")
    parser.add_argument("--records", type=Path, default=None, help="read and write records here instead")
    parser.add_argument("--png", type=Path, default=None, help="save each level's first frame in this folder")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    args = parser.parse_args(argv)
    if args.lifetimes < 1:
        parser.error(f"--lifetimes must be at least 1, got {args.lifetimes}")
    paths = sorted(LEVEL_DIR.glob("*.json")) if (args.all or args.table) else args.level
    if args.table:
        text = table(recorded_summaries(paths))
        print(text)
        write_table(text, args.lifetimes if args.baselines else 0)
        return 0
    if args.png is not None:
        save_first_frames(paths, args.png)
    started = time.perf_counter()
    jobs = [(p, args.draws, args.budget, args.seed, args.write, args.quiet, args.records) for p in paths]
    checks = []
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            for future in as_completed([pool.submit(run_one, *job) for job in jobs]):
                checks.append(future.result())
                print(report(checks[-1]), flush=True)
    else:
        for job in jobs:
            checks.append(run_one(*job))
            print(report(checks[-1]), flush=True)
    failed = [c.level.name for c in checks if not c.passed]
    print(f"\n{len(checks) - len(failed)}/{len(checks)} levels pass ({time.perf_counter() - started:.0f} s)")
    if failed:
        print("failing:", ", ".join(failed))
    if args.all:
        text = table({c.level.name: c.summary() for c in checks})
        print("\n" + text)
        if args.write:
            write_table(text, args.lifetimes if args.baselines else 0)
    return 1 if failed else 0


def write_table(text: str, lifetimes: int) -> None:
    """Write VALIDATION.md: the table, and the baselines over ``lifetimes`` test lifetimes unless 0."""
    extra = baselines(lifetimes) if lifetimes else ""
    TABLE.write_text(HEADER + text + extra, encoding="utf-8")
    print(f"wrote {TABLE}")


HEADER = """# Kinetix-NS test levels: validation

Generated by `python scripts/check_kinetix_levels.py --table --baselines` from the per-level records in
`validation/` (each written by `--level <file> --write`; `--all --write --baselines` reruns every
check first); criteria in `cicrl_bench/kinetix/validity.py`. *served*: shipped test physics profiles
(of 64) that satisfy the level's feasibility rules; *solver %*: share of them the physics-aware reference solver wins;
*fixed-best %*: share the best single fixed policy of the candidate pool wins; *gap*: their
difference in points (at least 25); *random*: uniformly random actions (i.i.d. per step /
piecewise-constant over 16 steps), 400 episodes each under the level's own physics and under the
served profiles (at most 10%); *do-nothing*: physics under which idling wins (must be 0);
*drift regimes*: regimes of the drift schedules whose every α (25-episode lifetimes) the solver wins.

"""


if __name__ == "__main__":
    sys.exit(main())
