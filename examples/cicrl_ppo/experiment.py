"""Static vs non-stationary vs domain-randomised training (the CICRL paper's section 5.2), scored as its Table 1.

For every budget, training regime and training seed, one run of :func:`.ppo.train` with the same
hyper-parameters on the regime's training ID (procedural rulesets), then the frozen policy is
scored on the held-out test rulesets under the static and the non-stationary schedule with
:func:`cicrl_bench.evaluate` (the same test lifetimes for every policy: lifetime ``k`` is reset with
``eval_seed + k``). A random agent is scored on the same lifetimes. :func:`write_results` turns
the saved results into a Markdown report with 95% bootstrap CIs over lifetimes, paired
differences between regimes, and figures.

A run's folder keeps ``summary.json``; a rerun with the same settings reuses it instead of training
again, so an interrupted experiment resumes where it stopped.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import json
import multiprocessing
import os
import platform
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import cicrl_bench
from cicrl_bench import EvaluationResult, RandomAgent, evaluate
from cicrl_bench.metrics import METRIC_KEYS, bootstrap_ci, compute_metrics, mean_return_by_episode

from .agent import evaluate_policy
from .flags import flag_parser, take
from .models import BACKBONES
from .ppo import Args, check_args, env_kwargs_of, load_policy, train
from .progress import duration

#: training regime -> (training env id, label as in the paper's Table 1)
REGIMES = {
    "static": ("CICRL/XLand-Static-v0", "Static"),
    "ns": ("CICRL/XLand-NS-v0", "Non-Static"),
    "dr": ("CICRL/XLand-DR-v0", "DR"),
}
#: test schedule -> test env id (always split="test")
TESTS = {"static": "CICRL/XLand-Static-v0", "ns": "CICRL/XLand-NS-v0"}
#: fields of :class:`.ppo.Args` the experiment sets per run (``out`` is the experiment's own flag)
RUN_FIELDS = ("env_id", "total_timesteps", "seed")


@dataclass
class Experiment:
    """The grid of runs and how they are scored; every other flag is a :class:`.ppo.Args` field."""

    budgets: str = field(default="3000000", metadata={"help": "comma-separated training budgets (env steps)"})
    regimes: str = field(default="static,ns,dr", metadata={"help": f"comma-separated, of {', '.join(REGIMES)}"})
    train_seeds: str = field(default="0", metadata={"help": "comma-separated training seeds"})
    eval_lifetimes: int = field(default=256, metadata={"help": "test lifetimes per policy and schedule"})
    eval_seed: int = field(default=0, metadata={"help": "test lifetime k is reset with eval_seed + k"})
    compare_backbones: int = field(
        default=0, metadata={"help": "budget of a GRU / GDN / transformer run on NS (0: skip)"}
    )
    workers: int = field(default=1, metadata={"help": "training runs at once (one process and one torch thread each)"})
    n_boot: int = field(default=2000, metadata={"help": "bootstrap replicates of every interval"})
    runs: str = field(default="runs/static_vs_ns", metadata={"help": "folder of the runs (logs, checkpoints, results)"})
    out: str = field(default="docs", metadata={"help": "folder of RESULTS.md; figures go to <out>/results/"})
    resume: bool = field(default=True, metadata={"help": "reuse finished runs with the same settings"})


def _ints(text: str, name: str) -> list[int]:
    try:
        values = [int(float(x)) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name} must be comma-separated integers, got {text!r}") from None
    if not values or min(values) < 0:
        raise ValueError(f"{name} must be comma-separated non-negative integers, got {text!r}")
    return values


def _regimes(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    unknown = [x for x in names if x not in REGIMES]
    if not names or unknown:
        raise ValueError(f"regimes must be comma-separated names of {', '.join(REGIMES)}, got {text!r}")
    return names


# -- runs --------------------------------------------------------------------------------------------
def _finished_training(args: Args) -> tuple[Any, dict[str, float]] | None:
    """The policy of a run whose checkpoint holds the last update with the same arguments, and its
    final log row; ``None`` when the run must be trained (again)."""
    out = Path(args.out)
    if not (out / "checkpoint.pt").exists() or not (out / "train_log.csv").exists():
        return None
    blob = torch.load(out / "checkpoint.pt", map_location="cpu", weights_only=False)
    steps = args.total_timesteps // (args.num_envs * args.num_steps) * args.num_envs * args.num_steps
    if blob["args"] != dataclasses.asdict(args) or blob["global_step"] != steps:
        return None
    policy, _ = load_policy(out / "checkpoint.pt")
    return policy, _read_rows(out)[-1]


def _finished_eval(path: Path, checkpoint: Path, env_id: str, kwargs: dict, lifetimes: int, seed: int) -> bool:
    """Whether ``path`` scores the current checkpoint on these test lifetimes already."""
    if not path.exists() or path.stat().st_mtime < checkpoint.stat().st_mtime:
        return False
    meta = EvaluationResult.load(path).metadata
    wanted = {"env_id": env_id, "env_kwargs": kwargs, "num_lifetimes": lifetimes, "seed": seed}
    return all(meta.get(k) == v for k, v in wanted.items())


def run_one(
    args: Args, eval_lifetimes: int, eval_seed: int, resume: bool = True, tests: Sequence[str] = tuple(TESTS)
) -> dict[str, Any]:
    """Train one policy, score it on the ``tests`` schedules, write and return its ``summary.json``.

    With ``resume``, a run whose checkpoint holds its last update is not trained again, and its
    finished evaluations are kept. A module-level function so that process pools can run it.
    """
    torch.set_num_threads(args.torch_threads)
    out = Path(args.out)
    summary_path = out / "summary.json"
    settings = {"args": dataclasses.asdict(args), "eval_lifetimes": eval_lifetimes, "eval_seed": eval_seed}
    if resume and summary_path.exists():
        summary = json.loads(summary_path.read_text())
        if all(summary.get(k) == v for k, v in settings.items()) and set(tests) <= set(summary["evals"]):
            print(f"reusing {summary_path}", flush=True)
            return summary
    finished = _finished_training(args) if resume else None
    if finished is None:
        trained = train(args)
        policy, global_step, wall_s = trained.policy, trained.global_step, trained.wall_s
    else:
        policy, last = finished
        global_step, wall_s = int(last["global_step"]), last["wall_s"]
        print(f"reusing the trained policy of {out}", flush=True)
    kwargs = env_kwargs_of(args, "test")
    evals = {}
    for test in tests:
        env_id, path = TESTS[test], out / "eval" / f"{test}.json"
        if not (resume and _finished_eval(path, out / "checkpoint.pt", env_id, kwargs, eval_lifetimes, eval_seed)):
            began = time.monotonic()
            evaluate_policy(policy, env_id, kwargs, lifetimes=eval_lifetimes, seed=eval_seed,
                            name=f"{args.backbone}-ppo", out=path, num_envs=min(eval_lifetimes, 256),
                            progress=False)  # fmt: skip
            print(f"scored {out} on {env_id} (test split, {eval_lifetimes} lifetimes) in "
                  f"{duration(time.monotonic() - began)}", flush=True)  # fmt: skip
        evals[test] = path.name
    summary = {
        **settings,
        "global_step": global_step,
        "wall_s": wall_s,
        "steps_per_s": global_step / wall_s,
        "parameters": sum(p.numel() for p in policy.parameters()),
        "evals": evals,
    }
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def random_baseline(base: Args, folder: Path, eval_lifetimes: int, eval_seed: int) -> dict[str, Path]:
    """The random agent scored on the test lifetimes of both schedules (cached in ``folder``)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    kwargs = env_kwargs_of(base, "test")
    for test, env_id in TESTS.items():
        path = folder / f"{test}.json"
        meta_ok = False
        if path.exists():
            meta = EvaluationResult.load(path).metadata
            meta_ok = meta.get("env_kwargs") == kwargs and meta.get("num_lifetimes") == eval_lifetimes
            meta_ok = meta_ok and meta.get("seed") == eval_seed
        if not meta_ok:
            probe = gym.make(env_id, **kwargs)
            agent = RandomAgent(probe.action_space)
            probe.close()
            evaluate(agent, env_id, num_lifetimes=eval_lifetimes, seed=eval_seed, env_kwargs=kwargs,
                     num_envs=min(eval_lifetimes, 256), progress=False).save(path)  # fmt: skip
        paths[test] = path
    return paths


def _job(base: Args, regime: str, budget: int, seed: int, folder: Path) -> Args:
    """The arguments of one run: ``base`` trained on ``regime`` for ``budget`` steps from ``seed``."""
    return dataclasses.replace(base, env_id=REGIMES[regime][0], total_timesteps=budget, seed=seed, out=str(folder))


def _run_all(jobs: list[tuple[Args, tuple[str, ...]]], exp: Experiment) -> list[dict[str, Any]]:
    """Run ``(args, tests)`` jobs, ``exp.workers`` at a time, in order of submission."""
    if exp.workers <= 1 or len(jobs) <= 1:
        return [run_one(a, exp.eval_lifetimes, exp.eval_seed, exp.resume, tests) for a, tests in jobs]
    ctx = multiprocessing.get_context("spawn")  # fresh workers: no inherited torch thread pools
    with cf.ProcessPoolExecutor(max_workers=exp.workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_one, a, exp.eval_lifetimes, exp.eval_seed, exp.resume, t) for a, t in jobs]
        return [f.result() for f in futures]


# -- statistics --------------------------------------------------------------------------------------
def paired_difference(
    a: EvaluationResult, b: EvaluationResult, metric: str, n_boot: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """``metric(a) − metric(b)`` and its 95% percentile-bootstrap CI, resampling the *same* lifetimes
    for both (they must be the same test lifetimes: same seeds, same dynamics)."""
    if not np.array_equal(a.dynamics, b.dynamics):
        raise ValueError("paired differences need results on the same lifetimes (same env, kwargs and seeds)")
    point = compute_metrics(a.returns, a.dynamics)[metric] - compute_metrics(b.returns, b.dynamics)[metric]
    rng = np.random.default_rng(seed)
    d = a.returns.shape[0]
    diffs = []
    for _ in range(n_boot):
        idx = rng.integers(0, d, size=d)
        value = (
            compute_metrics(a.returns[idx], a.dynamics[idx])[metric]
            - compute_metrics(b.returns[idx], b.dynamics[idx])[metric]
        )
        if np.isfinite(value):
            diffs.append(value)
    low, high = np.quantile(diffs, [0.025, 0.975]) if diffs else (np.nan, np.nan)
    return float(point), float(low), float(high)


@dataclass
class Scored:
    """A policy's results on both test schedules, with their CIs."""

    label: str
    results: dict[str, EvaluationResult]
    ci: dict[str, dict[str, tuple[float, float]]]
    summary: dict[str, Any] | None = None

    def value(self, test: str, metric: str) -> float:
        return self.results[test].metrics[metric]


def _score(label: str, paths: dict[str, Path], n_boot: int, summary: dict | None = None) -> Scored:
    results = {test: EvaluationResult.load(p) for test, p in paths.items()}
    ci = {t: bootstrap_ci(r.returns, r.dynamics, n_boot=n_boot) for t, r in results.items()}
    return Scored(label, results, ci, summary)


# -- the report --------------------------------------------------------------------------------------
def _num(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:+.3f}".replace("-", "−")


def _cell(s: Scored, test: str, metric: str) -> str:
    low, high = s.ci[test][metric]
    return f"{_num(s.value(test, metric))}<br>[{_num(low)}, {_num(high)}]"


def _overlap(a: Scored, b: Scored, test: str, metric: str) -> bool:
    (a0, a1), (b0, b1) = a.ci[test][metric], b.ci[test][metric]
    return not (a0 > b1 or b0 > a1)


TABLE_HEAD = (
    "| Model | Static eval<br>ZS-Return | Static eval<br>Seq-Return | Static eval<br>Δ_In-Context "
    "| NS eval<br>ZS-Return | NS eval<br>Seq-Return | NS eval<br>Δ_In-Context | NS eval<br>Δ_Switch "
    "| NS eval<br>Δ_Adapt |\n|---|---|---|---|---|---|---|---|---|"
)


def _table(rows: list[Scored]) -> str:
    lines = [TABLE_HEAD]
    for s in rows:
        cells = [_cell(s, "static", m) for m in ("zs_return", "seq_return", "delta_in_context")]
        cells += [_cell(s, "ns", m) for m in METRIC_KEYS]
        lines.append(f"| {s.label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _figure(width: float, height: float, cols: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, cols, i + 1) for i in range(cols)]


def _smooth(y: np.ndarray, window: int) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    out = np.empty_like(y)
    for i in range(len(y)):
        part = y[max(0, i - window + 1) : i + 1]
        part = part[np.isfinite(part)]
        out[i] = part.mean() if part.size else np.nan
    return out


def _read_rows(run_dir: Path) -> list[dict[str, float]]:
    with (run_dir / "train_log.csv").open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _read_log(run_dir: Path) -> dict[str, np.ndarray]:
    rows = _read_rows(run_dir)
    return {k: np.array([r[k] for r in rows]) for k in rows[0]} if rows else {}


def plot_learning_curves(groups: dict[str, list[tuple[str, Path]]], path: Path) -> Path:
    """Training inner-episode return vs env steps: one panel per group (budget), one line per run."""
    fig, axes = _figure(5.0 * len(groups), 3.6, cols=len(groups))
    for ax, (title, runs) in zip(axes, groups.items()):
        for label, run_dir in runs:
            log = _read_log(run_dir)
            if log:
                window = max(1, len(log["global_step"]) // 20)
                ax.plot(log["global_step"], _smooth(log["episode_return"], window), label=label)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("training env steps")
        ax.set_ylabel("inner-episode return (train, smoothed)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_adaptation(rows: list[Scored], title: str, path: Path) -> Path:
    """Mean test return by inner episode (95% bootstrap band over lifetimes), per schedule."""
    fig, axes = _figure(10.0, 3.6, cols=2)
    rng = np.random.default_rng(0)
    for ax, test in zip(axes, ("static", "ns")):
        for s in rows:
            r = s.results[test].returns
            mean = mean_return_by_episode(r)
            boots = np.stack([r[rng.integers(0, len(r), len(r))].mean(axis=0) for _ in range(500)])
            low, high = np.quantile(boots, [0.025, 0.975], axis=0)
            episodes = np.arange(1, len(mean) + 1)
            (line,) = ax.plot(episodes, mean, label=s.label, marker="o", markersize=2)
            ax.fill_between(episodes, low, high, color=line.get_color(), alpha=0.15)
        ax.set_title(f"{title}: {'NS' if test == 'ns' else 'Static'} test (band: 95% bootstrap CI)", fontsize=9)
        ax.set_xlabel("inner episode of the lifetime")
        ax.set_ylabel("mean return")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_budgets(budgets: list[int], by_budget: dict[int, dict[str, Scored]], path: Path) -> Path:
    """Δ_Switch and Seq-Return on the NS test vs training budget, per regime (95% CI bars)."""
    fig, axes = _figure(10.0, 3.6, cols=2)
    for ax, metric, name in zip(axes, ("delta_switch", "seq_return"), ("Δ_Switch", "Seq-Return")):
        labels = sorted({label for rows in by_budget.values() for label in rows})
        for label in labels:
            xs = [b for b in budgets if label in by_budget[b]]
            ys = np.array([by_budget[b][label].value("ns", metric) for b in xs])
            cis = np.array([by_budget[b][label].ci["ns"][metric] for b in xs])
            if len(xs):
                yerr = np.abs(np.stack([ys - cis[:, 0], cis[:, 1] - ys]))
                ax.errorbar(xs, ys, yerr=yerr, marker="o", capsize=3, label=label)
        ax.set_xscale("log")
        ax.set_xlabel("training budget (env steps)")
        ax.set_ylabel(f"{name}, NS test")
        ax.axhline(0.0, color="gray", linewidth=0.6)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


def _verdicts(rows: dict[str, Scored], random: Scored, n_boot: int) -> tuple[list[str], dict[str, Any]]:
    """Plain sentences on the two targets, and the numbers behind them."""
    lines: list[str] = []
    facts: dict[str, Any] = {}
    ns, st = rows.get("ns"), rows.get("static")
    for key, s in rows.items():
        low, high = s.ci["static"]["delta_adapt"]
        emerged = low > 0
        facts[f"{key}_adapts"] = emerged
        lines.append(
            f"- {s.label} on the Static test: Δ_Adapt {_num(s.value('static', 'delta_adapt'))} "
            f"[{_num(low)}, {_num(high)}]: in-context adaptation "
            + ("**has emerged** (later episodes of a ruleset beat its first)." if emerged else
               "has **not** emerged (no gain from the episodes already seen under the same ruleset).")
        )  # fmt: skip
    if ns is not None and st is not None:
        d, lo, hi = paired_difference(ns.results["ns"], st.results["ns"], "delta_switch", n_boot)
        overlap = _overlap(ns, st, "ns", "delta_switch")
        above = ns.value("ns", "delta_switch") > st.value("ns", "delta_switch")
        met = above and not overlap
        facts.update(gap=(d, lo, hi), switch_target=met)
        lines.append(
            f"- **Δ_Switch, NS test: Non-Static-trained {_num(ns.value('ns', 'delta_switch'))} vs Static-trained "
            f"{_num(st.value('ns', 'delta_switch'))}.** The 95% CIs {'overlap' if overlap else 'do not overlap'}; "
            f"the paired difference on the same {ns.results['ns'].num_lifetimes} test lifetimes is {_num(d)} "
            f"[{_num(lo)}, {_num(hi)}], which {'excludes' if lo > 0 or hi < 0 else 'includes'} 0. "
            f"Target (NS above Static, non-overlapping CIs): **{'met' if met else 'not met'}**."
        )
    for key, s in rows.items():
        out = []
        for test in ("ns", "static"):
            above = s.ci[test]["seq_return"][0] > random.ci[test]["seq_return"][1]
            out.append(
                f"{'NS' if test == 'ns' else 'Static'} test Seq-Return {_num(s.value(test, 'seq_return'))} vs random "
                f"{_num(random.value(test, 'seq_return'))} ({'above, CIs apart' if above else 'not clearly above'})"
            )
            facts[f"{key}_above_random_{test}"] = above
        lines.append(f"- {s.label}: " + "; ".join(out) + ".")
    return lines, facts


def _reading(
    gap_rows: list[tuple[int, int, dict[str, Scored], dict[str, Any]]],
    random: Scored,
    largest: int,
    seeds: int,
    steps_per_s: float,
) -> list[str]:
    """The verdicts over every budget, in plain words: targets, trend of the gap, what a larger budget costs."""

    def budgets_where(test) -> str:
        hits = sorted(
            {f"{b:,}" for b, _, rows, facts in gap_rows if test(rows, facts)}, key=lambda x: int(x.replace(",", ""))
        )
        return ", ".join(hits) if hits else "none"

    met = budgets_where(lambda rows, facts: facts["switch_target"])
    above = budgets_where(lambda rows, facts: all(facts.get(f"{k}_above_random_ns") for k in rows))
    adapts = sorted(
        {f"{REGIMES[k][1]} at {b:,}" for b, _, rows, facts in gap_rows for k in rows if facts[f"{k}_adapts"]}
    )
    gaps = [(b, *facts["gap"]) for b, _, _, facts in sorted(gap_rows, key=lambda row: row[:2])]
    above_zero = [f"{b:,}" for b, _, lo, _ in gaps if lo > 0]
    below_zero = [f"{b:,}" for b, _, _, hi in gaps if hi < 0]
    sign = [f"above 0 at {', '.join(above_zero)}"] if above_zero else []
    sign += [f"below 0 (the opposite of the paper's sign) at {', '.join(below_zero)}"] if below_zero else []
    noisy = []  # random's Δs whose CI excludes 0: what the test lifetimes' sampling noise alone gives
    for test in ("static", "ns"):
        for key, name in (
            ("delta_in_context", "Δ_In-Context"),
            ("delta_switch", "Δ_Switch"),
            ("delta_adapt", "Δ_Adapt"),
        ):
            lo, hi = random.ci[test][key]
            if lo > 0 or hi < 0:
                where = "NS" if test == "ns" else "Static"
                noisy.append(f"{name} {_num(random.value(test, key))} [{_num(lo)}, {_num(hi)}] on the {where} test")
    lines = [
        "## Reading",
        "",
        f"- Target, Non-Static-trained Δ_Switch above Static-trained with non-overlapping CIs — budgets where met: "
        f"{met}.",
        f"- Every trained policy above random on the NS test (Seq-Return, CIs apart) — budgets: {above}.",
        f"- In-context adaptation (Static test Δ_Adapt above 0, CI included): {', '.join(adapts) or 'none'}.",
        "- The paired Δ_Switch difference (Non-Static − Static) from the smallest to the largest budget: "
        + ", ".join(f"{_num(d)} [{_num(lo)}, {_num(hi)}]" for _, d, lo, hi in gaps)
        + (f"; its CI lies {' and '.join(sign)}." if sign else "; every CI includes 0."),
        f"- The CICRL paper trains 1e10 steps per model (Table 5); the largest budget here, {largest:,}, is "
        f"{1e10 / largest:,.0f} times less. At {steps_per_s:,.0f} steps/s, ten times the largest budget takes about "
        f"{duration(10 * largest / steps_per_s)} per regime on one core of this machine, and 1e9 steps about "
        f"{1e9 / steps_per_s / 86400:,.1f} days.",
    ]
    if noisy:
        lines.append(
            "- Calibration: the random agent cannot use its context, yet some of its CIs exclude 0: "
            + "; ".join(noisy)
            + ". That is the sampling noise of these test lifetimes (ZS-Return rests on one episode per "
            "phase), shared by every policy because all meet the same lifetimes: read a trained policy's Δ against "
            "random's, and a single CI that barely excludes 0 as no evidence (`--eval-lifetimes` narrows them)."
        )
    if seeds == 1:
        lines.append(
            "- One training seed per regime: the CIs cover the test lifetimes, not the spread between training runs, "
            "so a difference between regimes at one budget can be a training-seed effect (`--train-seeds 0,1,2` "
            "measures it)."
        )
    if met == "none" and not adapts:
        lines.append(
            "- The effect needs policies that use their context: Δ_Switch measures what stale context costs after a "
            "change, so it can only separate training regimes in the paper's direction once Δ_Adapt is clearly "
            "positive. No policy here reaches that, so the budget this effect needs is larger than the largest run "
            "here."
        )
    elif met == "none":
        lines.append(
            "- In-context adaptation has begun to emerge, but the Δ_Switch gap between the regimes is not resolved at "
            "these budgets: the budget the effect needs is larger than the largest run here (more test lifetimes "
            "narrow the CIs; more training seeds tell a regime effect from a seed effect)."
        )
    return [*lines, ""]


def _span(run_dirs: Sequence[Path]) -> float:
    """Seconds from the first run's training start (its ``args.json``) to the last run's end (its
    ``summary.json``): the experiment's wall time, also when a later invocation reuses the runs."""
    starts = [(d / "args.json").stat().st_mtime for d in run_dirs]
    ends = [(d / "summary.json").stat().st_mtime for d in run_dirs]
    return max(ends) - min(starts)


def write_results(
    exp: Experiment,
    base: Args,
    summaries: dict[tuple[int, str, int], dict[str, Any]],
    random_paths: dict[str, Path],
    backbone_summaries: dict[str, dict[str, Any]],
    wall_s: float,
    argv: Sequence[str],
) -> Path:
    """Write ``<out>/RESULTS.md`` and its figures from the saved run results."""
    out = Path(exp.out)
    figures = out / "results"
    figures.mkdir(parents=True, exist_ok=True)
    budgets, regimes, seeds = (
        _ints(exp.budgets, "budgets"),
        _regimes(exp.regimes),
        _ints(exp.train_seeds, "train_seeds"),
    )
    runs = Path(exp.runs)
    random = _score("Random", random_paths, exp.n_boot)
    bb = base.backbone.upper() if base.backbone != "transformer" else "Transformer"

    def label(regime: str, seed: int) -> str:
        return f"{bb} ({REGIMES[regime][1]})" + (f", seed {seed}" if len(seeds) > 1 else "")

    scored: dict[int, dict[int, dict[str, Scored]]] = {}
    for (budget, regime, seed), summary in summaries.items():
        run_dir = Path(summary["args"]["out"])
        paths = {t: run_dir / "eval" / name for t, name in summary["evals"].items()}
        scored.setdefault(budget, {}).setdefault(seed, {})[regime] = _score(label(regime, seed), paths, exp.n_boot,
                                                                           summary)  # fmt: skip

    example = next(iter(summaries.values()))
    sps = [s["steps_per_s"] for s in summaries.values()]
    every = [*summaries.values(), *backbone_summaries.values()]
    span = _span([Path(s["args"]["out"]) for s in every])
    lines = [
        "# Static vs non-stationary training on XLand-NS",
        "",
        "The CICRL paper's central experiment (section 5.2, Table 1) at CPU scale: one sequence policy, trained "
        "with the same hyper-parameters, budget and seeds on `CICRL/XLand-Static-v0` (one ruleset per lifetime), "
        "`CICRL/XLand-NS-v0` (the ruleset changes every U(1, 10) inner episodes) and `CICRL/XLand-DR-v0` (a new "
        "ruleset every inner episode), on procedural training rulesets; then each frozen policy is scored on the "
        'held-out test rulesets (`split="test"`) under the static schedule and the NS one. Metrics are those '
        "of section 4.3 (ZS-Return = mean return at first encounters); brackets are 95% percentile-bootstrap "
        f"CIs over the {exp.eval_lifetimes} test lifetimes ({exp.n_boot} replicates). Every policy and the "
        f"random agent meet the same test lifetimes (lifetime k reset with seed {exp.eval_seed} + k).",
        "",
        "This file is written by the command below; rerun it to regenerate every number and figure.",
        "",
        "```bash",
        "python examples/static_vs_ns_experiment.py " + " ".join(shlex.quote(a) for a in argv),
        "```",
        "",
        "## Set-up",
        "",
        f"- Env: XLand-NS, `{base.env_kwargs}`, {base.episodes} inner episodes per lifetime, 9×9 room, 5×5 view.",
        f"- Policy: {bb} backbone, d_model {base.d_model}, {base.layers} layer(s), "
        f"{example['parameters']:,} parameters; XLand TstepEncoder (tile/colour embeddings, 3-layer 2×2 CNN, "
        "previous-action embedding, previous reward, episode-start flag); linear critic, Tanh-MLP actor.",
        f"- PPO: {base.num_envs} envs × {base.num_steps} steps per update, truncated BPTT {base.bptt}, "
        f"{base.num_minibatches} minibatches, {base.update_epochs} epoch, lr {base.learning_rate:g}, γ {base.gamma}, "
        f"λ {base.gae_lambda}, clip {base.clip_coef}, entropy {base.ent_coef}, value {base.vf_coef}, "
        f"grad-norm {base.max_grad_norm}; state reset only at lifetime ends.",
        f"- Budgets: {', '.join(f'{b:,}' for b in budgets)} env steps per regime; training seeds: "
        f"{', '.join(map(str, seeds))}.",
        f"- Machine: {platform.machine()}, {os.cpu_count()} CPU cores (shared), Python {platform.python_version()}, "
        f"torch {torch.__version__}, cicrl-bench {cicrl_bench.__version__}, one torch thread per run, "
        f"{exp.workers} run(s) at once; load average {os.getloadavg()[0]:.1f} when this file was written.",
        f"- Training speed: {min(sps):,.0f}–{max(sps):,.0f} env steps/s per run (rollout + update, one core each); "
        f"training wall time summed over the runs: {duration(sum(s['wall_s'] for s in every))}. The runs span "
        f"{duration(span)} from the first training start to the last evaluation's end ({exp.workers} at once); the "
        f"invocation that wrote this file took {duration(wall_s)} (finished runs are reused). One hour of one core "
        f"at the mean speed is about {3600 * float(np.mean(sps)) / 1e6:.1f}M steps.",
        "",
    ]
    if backbone_summaries:
        lines += ["## Backbone comparison", "",
                  f"Each backbone trained on `CICRL/XLand-NS-v0` for {exp.compare_backbones:,} steps with the "
                  "hyper-parameters above (seed of the first training seed), scored on the NS test. The backbone of "
                  "the experiment below is the one `--backbone` names.", "",
                  "| Backbone | parameters | steps/s | NS test Seq-Return | NS test Δ_In-Context | last train return |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        compared = {}
        for name, summary in backbone_summaries.items():
            run_dir = Path(summary["args"]["out"])
            s = compared[name] = _score(
                name, {t: run_dir / "eval" / n for t, n in summary["evals"].items()}, exp.n_boot
            )
            log = _read_log(run_dir)
            last = float(np.nanmean(log["episode_return"][-max(1, len(log["episode_return"]) // 10) :]))
            cells = [f"{summary['parameters']:,}", f"{summary['steps_per_s']:,.0f}", _cell(s, "ns", "seq_return"),
                     _cell(s, "ns", "delta_in_context"), f"{last:.3f}"]  # fmt: skip
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        best = max(compared, key=lambda n: compared[n].value("ns", "seq_return"))
        speeds = {n: summary["steps_per_s"] for n, summary in backbone_summaries.items()}
        fastest = max(speeds, key=speeds.__getitem__)
        ratio = speeds[fastest] / min(speeds.values())
        ties = [n for n in compared if n != best and _overlap(compared[n], compared[best], "ns", "seq_return")]
        lines += ["", f"Highest NS-test Seq-Return at this budget: {best}"
                  + (f" (CIs overlap with {', '.join(ties)})" if ties else " (CIs apart from the others)")
                  + f"; fastest to train: {fastest}, which at a fixed wall time sees {ratio:.1f}× the steps of "
                  f"the slowest.", ""]  # fmt: skip

    by_budget: dict[int, dict[str, Scored]] = {}
    gap_rows = []
    for budget in budgets:
        lines += [f"## {budget:,} training steps per regime", ""]
        for seed in seeds:
            rows = scored.get(budget, {}).get(seed, {})
            ordered = [rows[r] for r in regimes if r in rows]
            lines += [_table([*ordered, random]), ""]
            verdicts, facts = _verdicts(rows, random, exp.n_boot)
            lines += [*verdicts, ""]
            if "gap" in facts:
                gap_rows.append((budget, seed, rows, facts))
            if seed == seeds[0]:
                by_budget[budget] = {s.label: s for s in ordered} | {"Random": random}
                png = plot_adaptation([*ordered, random], f"{budget:,} steps", figures / f"adaptation_{budget}.png")
                lines += [f"![test returns by inner episode, {budget:,} steps](results/{png.name})", ""]
        walls = [summaries[(budget, r, s)]["wall_s"] for r in regimes for s in seeds if (budget, r, s) in summaries]
        lines += [f"Training wall time per run: {duration(min(walls))}–{duration(max(walls))}.", ""]

    curves = {f"{b:,} steps": [(REGIMES[r][1], runs / f"{b}" / f"{r}-seed{seeds[0]}") for r in regimes]
              for b in budgets}  # fmt: skip
    png = plot_learning_curves(curves, figures / "learning_curves.png")
    lines += ["## Learning curves", "", f"![training return vs steps](results/{png.name})", ""]

    if gap_rows:
        lines += [
            "## How the gap moves with budget",
            "",
            "Δ_Switch on the NS test, Non-Static-trained minus Static-trained (paired bootstrap over the same test "
            "lifetimes), beside each policy's Seq-Return on the NS test.",
            "",
            "| budget | seed | Δ_Switch (Non-Static) | Δ_Switch (Static) | difference [95% CI] | target met "
            "| Seq-Return NS test (Non-Static / Static / random) |",
            "|---|---|---|---|---|---|---|",
        ]
        for budget, seed, rows, facts in gap_rows:
            d, lo, hi = facts["gap"]
            lines.append(
                f"| {budget:,} | {seed} | {_num(rows['ns'].value('ns', 'delta_switch'))} "
                f"| {_num(rows['static'].value('ns', 'delta_switch'))} | {_num(d)} [{_num(lo)}, {_num(hi)}] "
                f"| {'yes' if facts['switch_target'] else 'no'} | {_num(rows['ns'].value('ns', 'seq_return'))} / "
                f"{_num(rows['static'].value('ns', 'seq_return'))} / {_num(random.value('ns', 'seq_return'))} |"
            )
        lines.append("")
        if len(budgets) > 1:
            png = plot_budgets(budgets, by_budget, figures / "budgets.png")
            lines += [f"![Δ_Switch and Seq-Return vs budget](results/{png.name})", ""]
        lines += _reading(gap_rows, random, max(budgets), len(seeds), float(np.mean(sps)))
    path = out / "RESULTS.md"
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None, description: str | None = None) -> Path:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = flag_parser(Experiment, Args, exclude=RUN_FIELDS, description=description)
    ns = parser.parse_args(argv)
    exp = take(Experiment, ns)
    base = take(Args, ns)
    check_args(dataclasses.replace(base, total_timesteps=10**12))
    budgets, regimes, seeds = (
        _ints(exp.budgets, "budgets"),
        _regimes(exp.regimes),
        _ints(exp.train_seeds, "train_seeds"),
    )
    if exp.eval_lifetimes < 2:
        raise ValueError(f"eval_lifetimes must be >= 2 for confidence intervals, got {exp.eval_lifetimes}")
    gym.register_envs(cicrl_bench)
    start = time.monotonic()
    runs = Path(exp.runs)

    keys = [(b, r, s) for b in budgets for r in regimes for s in seeds]
    jobs = [(_job(base, r, b, s, runs / f"{b}" / f"{r}-seed{s}"), tuple(TESTS)) for b, r, s in keys]
    names = list(BACKBONES) if exp.compare_backbones else []
    for name in names:  # the comparison is scored on the NS test only
        job = _job(
            dataclasses.replace(base, backbone=name), "ns", exp.compare_backbones, seeds[0], runs / "backbones" / name
        )
        jobs.append((job, ("ns",)))
    done = _run_all(jobs, exp)
    summaries = dict(zip(keys, done))
    backbone_summaries = dict(zip(names, done[len(keys) :]))
    random_paths = random_baseline(base, runs / "random", exp.eval_lifetimes, exp.eval_seed)
    path = write_results(exp, base, summaries, random_paths, backbone_summaries, time.monotonic() - start, argv)
    print(f"wrote {path}")
    return path
