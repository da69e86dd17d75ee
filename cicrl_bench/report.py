"""PNG reports of one or more evaluations: the adaptation curve and Δ_t within a phase (the CICRL
paper's appendix C), with the intervals of :func:`cicrl_bench.compare.compare`.

Every band and error bar is the comparison's percentile interval (the same stratified bootstrap
over runs and lifetimes as the printed table, at the same level), and says so in the legend. File
names derive from the inputs (:func:`report_paths`), so reports of different results files in one
folder never overwrite each other.

Needs matplotlib (the ``plot`` extra: ``pip install cicrl-bench[plot]``), imported only when a
plot is drawn. Figures are drawn with the Agg canvas directly, so no pyplot state or display is
touched.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .compare import Comparison

PLOTS = ("mean_return", "phase_delta")
#: Longest stem of a report's file names before it is shortened with a hash.
MAX_STEM = 80
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def report_stem(inputs: Sequence[str | Path]) -> str:
    """The common stem of a report's files: the input's stem, or the stems joined by ``_vs_``
    (shortened with a hash of the full list when long)."""
    stems = [Path(p).stem for p in inputs]
    if not stems:
        raise ValueError("a report needs at least one input")
    joined = "_vs_".join(stems)
    if len(joined) <= MAX_STEM:
        return joined
    digest = hashlib.sha256("\n".join(str(Path(p)) for p in inputs).encode()).hexdigest()[:8]
    return f"{stems[0][:40]}_vs_{len(stems) - 1}_more_{digest}"


def report_paths(inputs: Sequence[str | Path], out_dir: str | Path) -> dict[str, Path]:
    """``{plot: path}`` of the PNGs a report of ``inputs`` writes into ``out_dir``."""
    stem = report_stem(inputs)
    return {name: Path(out_dir) / f"{stem}.{name}.png" for name in PLOTS}


def _figure(width: float = 7.0, height: float = 4.0) -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install 'cicrl-bench[plot]'") from None
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _title(comparison: Comparison) -> str:
    names = list(comparison.groups)
    envs = sorted({r.metadata["env_id"] for rs in comparison.groups.values() for r in rs})
    return f"{', '.join(envs)} · {' vs '.join(names)}"


def _counts(comparison: Comparison, name: str) -> str:
    results = comparison.groups[name]
    lifetimes = sum(r.num_lifetimes for r in results)
    return f"{len(results)} run{'s' * (len(results) != 1)}, {lifetimes} lifetimes"


def plot_mean_return(comparison: Comparison, path: str | Path) -> Path:
    """Mean return per inner episode of every group, its interval as a band, and the switches.

    Vertical lines mark the episodes where lifetimes switch dynamics; their opacity is the share
    of lifetimes switching there (fixed schedules give solid lines, random ones faint ones).
    """
    fig = _figure()
    ax = fig.add_subplot()
    results = [r for rs in comparison.groups.values() for r in rs]
    lengths = {r.episodes for r in results}
    if len(lengths) == 1:
        share = np.mean([r.switch_mask.mean(axis=0) for r in results], axis=0)
        for ep, s in zip(range(1, len(share) + 1), share):
            if s > 0:
                ax.axvline(ep, color="tab:red", alpha=0.15 + 0.6 * s, linewidth=1)
        ax.plot([], [], color="tab:red", linewidth=1, label="switch (opacity: share of lifetimes)")
    for i, (name, (mean, low, high)) in enumerate(comparison.curves.items()):
        color = COLORS[i % len(COLORS)]
        episodes = np.arange(1, len(mean) + 1)
        ax.fill_between(episodes, low, high, color=color, alpha=0.2, label=f"{name}: {comparison.interval_label()}")
        ax.plot(
            episodes,
            mean,
            color=color,
            marker="o",
            markersize=3,
            label=f"{name}: mean return ({_counts(comparison, name)})",
        )
        zs = comparison.estimates[name]["zs_return"].value
        ax.axhline(zs, color=color, linestyle="--", linewidth=1, label=f"{name}: ZS-Return")
    ax.set_xlabel("inner episode of the lifetime")
    ax.set_ylabel("return")
    ax.set_title(_title(comparison), fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def plot_phase_delta(comparison: Comparison, path: str | Path) -> Path:
    """Δ_t = R − R_ZS by episode within a phase (the CICRL paper's Tables 7/11) as grouped bars,
    with the interval as error bars and the number of episodes behind each bar above it."""
    fig = _figure(6.0, 3.8)
    ax = fig.add_subplot()
    names = list(comparison.phases)
    width = 0.8 / max(1, len(names))
    for i, name in enumerate(names):
        delta, low, high, counts = comparison.phases[name]
        positions = np.arange(1, len(delta) + 1) + (i - (len(names) - 1) / 2) * width
        reached = np.isfinite(delta)
        err = np.vstack([delta - low, high - delta])[:, reached]
        ax.bar(
            positions[reached],
            delta[reached],
            width=width,
            color=COLORS[i % len(COLORS)],
            yerr=np.where(np.isfinite(err), np.maximum(err, 0.0), 0.0),
            capsize=3,
            label=f"{name} (error bars: {comparison.interval_label()})",
        )
        for x, y, hi, n in zip(positions[reached], delta[reached], high[reached], counts[reached]):
            top = hi if np.isfinite(hi) else y
            ax.annotate(
                f"n={int(n)}",
                (x, max(top, 0.0)),
                ha="center",
                va="bottom",
                fontsize=6,
                xytext=(0, 2),
                textcoords="offset points",
            )
    ax.axhline(0.0, color="black", linewidth=0.8)
    length = max((len(comparison.phases[n][0]) for n in names), default=0)
    ax.set_xticks(np.arange(1, length + 1))
    ax.set_xlabel("episode within a phase (n: episodes behind the bar)")
    ax.set_ylabel("Δ_t = R − R_ZS")
    ax.set_title(_title(comparison), fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def write_report(comparison: Comparison, paths: dict[str, Path]) -> list[Path]:
    """Draw both plots to ``paths`` (from :func:`report_paths`; folders created); return them."""
    for p in paths.values():
        p.parent.mkdir(parents=True, exist_ok=True)
    return [plot_mean_return(comparison, paths["mean_return"]), plot_phase_delta(comparison, paths["phase_delta"])]
