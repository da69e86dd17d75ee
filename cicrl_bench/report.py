"""PNG reports of an evaluation: the adaptation curve and the within-phase Δ_t (seed appendix C).

Needs matplotlib (the ``plot`` extra: ``pip install cicrl-bench[plot]``), imported only when a
plot is drawn. Figures are drawn with the Agg canvas directly, so no pyplot state or display is
touched.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .evaluation.result import EvaluationResult
from .metrics import delta_by_phase_episode, mean_return_by_episode

MEAN_RETURN_PNG = "mean_return.png"
PHASE_DELTA_PNG = "phase_delta.png"


def _figure(width: float = 7.0, height: float = 4.0):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install 'cicrl-bench[plot]'") from None
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _title(result: EvaluationResult) -> str:
    meta = result.metadata
    return f"{meta.get('env_id')} · {meta.get('agent')} · {result.num_lifetimes} lifetimes"


def plot_mean_return(result: EvaluationResult, path: str | Path) -> Path:
    """Mean return per inner episode (±1 standard error over lifetimes) with the ZS-Return level.

    Vertical lines mark the episodes where lifetimes switch dynamics; their opacity is the share
    of lifetimes switching there (fixed schedules give solid lines, random ones faint ones).
    """
    episodes = np.arange(1, result.episodes + 1)
    mean = mean_return_by_episode(result.returns)
    se = result.returns.std(axis=0, ddof=1) / np.sqrt(result.num_lifetimes) if result.num_lifetimes > 1 else 0 * mean
    switch_share = result.switch_mask.mean(axis=0)

    fig = _figure()
    ax = fig.add_subplot()
    for ep, share in zip(episodes, switch_share):
        if share > 0:
            ax.axvline(ep, color="tab:red", alpha=0.15 + 0.6 * share, linewidth=1)
    ax.plot([], [], color="tab:red", linewidth=1, label="switch (opacity: share of lifetimes)")
    ax.fill_between(episodes, mean - se, mean + se, color="tab:blue", alpha=0.2)
    ax.plot(episodes, mean, color="tab:blue", marker="o", markersize=3, label="mean return")
    ax.axhline(result.metrics["zs_return"], color="gray", linestyle="--", label="ZS-Return")
    ax.set_xlabel("inner episode of the lifetime")
    ax.set_ylabel("return")
    ax.set_title(_title(result), fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def plot_phase_delta(result: EvaluationResult, path: str | Path, max_len: int = 5) -> Path:
    """Δ_t = R − R_ZS by episode within a phase (seed Tables 7/11), as bars."""
    delta = delta_by_phase_episode(result.returns, result.dynamics, max_len=max_len)
    positions = np.arange(1, len(delta) + 1)
    reached = np.isfinite(delta)

    fig = _figure(5.0, 3.5)
    ax = fig.add_subplot()
    colors = ["tab:blue" if d >= 0 else "tab:red" for d in delta[reached]]
    ax.bar(positions[reached], delta[reached], color=colors)
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xticks(positions)
    ax.set_xlabel("episode within a phase")
    ax.set_ylabel("Δ_t = R − R_ZS")
    ax.set_title(_title(result), fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def write_report(result: EvaluationResult, out_dir: str | Path) -> list[Path]:
    """Write both PNGs into ``out_dir`` (created if needed); return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [plot_mean_return(result, out / MEAN_RETURN_PNG), plot_phase_delta(result, out / PHASE_DELTA_PNG)]
