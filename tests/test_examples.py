"""The example scripts run end to end on a tiny budget and write their results (skipped without torch /
stable-baselines3). Each runs in a subprocess, as a user would run it, so these are slow tests."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cicrl_bench.evaluation import EvaluationResult

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow

TINY_PPO = (
    "--num-envs", "4", "--num-steps", "32", "--bptt", "16", "--num-minibatches", "2", "--d-model", "16",
    "--episodes", "2", "--env-kwargs", '{"preset": "trivial", "max_steps": 12}', "--log-interval", "0",
)  # fmt: skip


def _run(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    return run


def test_sequence_policy_adapter_trains_evaluates_and_reports(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("matplotlib")
    out = tmp_path / "run"
    run = _run(
        "sequence_policy_adapter.py",
        *TINY_PPO,
        *("--backbone", "gdn", "--total-timesteps", "256", "--eval-lifetimes", "3"),
        *("--eval-env-ids", "CICRL/XLand-NS-v0,CICRL/XLand-Static-v0", "--out", str(out)),
        cwd=tmp_path,
    )
    assert "steps/s" in run.stdout and "ETA" in run.stdout and "Δ_Adapt" in run.stdout
    with (out / "train_log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(float(r["global_step"])) for r in rows] == [128, 256]
    assert json.loads((out / "args.json").read_text())["backbone"] == "gdn"
    assert (out / "checkpoint.pt").is_file()
    for name in ("XLand-NS-v0", "XLand-Static-v0"):
        result = EvaluationResult.load(out / "eval" / f"{name}.json")
        assert result.returns.shape == (3, 2)
        assert result.metadata["agent"] == "gdn-ppo"
        assert result.metadata["env_kwargs"] == {"preset": "trivial", "max_steps": 12, "split": "test", "episodes": 2}
        assert sorted(p.suffix for p in (out / "eval" / name).iterdir()) == [".png", ".png"]


def test_sequence_policy_adapter_trains_on_kinetix_pixels(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "run"
    _run(
        "sequence_policy_adapter.py",
        *("--env-id", "CICRL/Kinetix-NS-v0", "--env-kwargs", '{"image_size": 32, "max_steps": 8}'),
        *("--num-envs", "2", "--num-steps", "16", "--bptt", "8", "--num-minibatches", "2", "--d-model", "16"),
        *("--episodes", "2", "--total-timesteps", "32", "--eval-lifetimes", "2", "--no-report", "--out", str(out)),
        cwd=tmp_path,
    )
    result = EvaluationResult.load(out / "eval" / "Kinetix-NS-v0.json")
    assert result.returns.shape == (2, 2)


def test_recurrent_ppo_xland(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "ppo.json"
    run = _run(
        "recurrent_ppo_xland.py",
        *("--total-timesteps", "64", "--num-envs", "2", "--n-steps", "32", "--lstm-hidden", "16"),
        *("--features-dim", "16", "--eval-lifetimes", "2", "--episodes", "2", "--out", str(out)),
        cwd=tmp_path,
    )
    assert "steps/s" in run.stdout and "Δ_Adapt" in run.stdout
    result = EvaluationResult.load(out)
    assert result.returns.shape == (2, 2)
    assert result.metadata["agent"] == "RecurrentPPO"
    assert result.metadata["env_kwargs"] == {"preset": "trivial", "episodes": 2, "split": "test"}


def test_recurrent_ppo_kinetix(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "ppo.json"
    _run(
        "recurrent_ppo_kinetix.py",
        *("--total-timesteps", "32", "--num-envs", "2", "--n-steps", "16", "--lstm-hidden", "16"),
        *("--features-dim", "16", "--eval-lifetimes", "2", "--episodes", "2"),
        *("--env-kwargs", '{"image_size": 32, "max_steps": 8}', "--out", str(out)),
        cwd=tmp_path,
    )
    result = EvaluationResult.load(out)
    assert result.returns.shape == (2, 2)
    assert result.metadata["env_id"] == "CICRL/Kinetix-NS-v0"


def test_static_vs_ns_experiment_writes_results_and_reuses_runs(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("matplotlib")
    args = (
        *TINY_PPO,
        *("--budgets", "128,256", "--eval-lifetimes", "4", "--n-boot", "20", "--compare-backbones", "128"),
        *("--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "docs")),
    )
    _run("static_vs_ns_experiment.py", *args, cwd=tmp_path)
    text = (tmp_path / "docs" / "RESULTS.md").read_text()
    for needle in ("GRU (Static)", "GRU (Non-Static)", "GRU (DR)", "| Random |", "Δ_Switch", "Backbone comparison",
                   "How the gap moves with budget", "static_vs_ns_experiment.py --num-envs 4", "The runs span",
                   "One training seed per regime", "The paired Δ_Switch difference",
                   "Highest NS-test Seq-Return at this budget"):  # fmt: skip
        assert needle in text
    figures = sorted(p.name for p in (tmp_path / "docs" / "results").iterdir())
    assert figures == ["adaptation_128.png", "adaptation_256.png", "budgets.png", "learning_curves.png"]
    again = _run("static_vs_ns_experiment.py", *args, cwd=tmp_path)
    assert again.stdout.count("reusing") == 3 + 3 * 2  # backbones + regimes x budgets: nothing retrained
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    regenerated = (tmp_path / "docs" / "RESULTS.md").read_text().splitlines()
    assert [line for line in regenerated if line.startswith("| ")] == rows  # same numbers from the reused runs
    # an interrupted run (summary not yet written) keeps its finished training and evaluations
    (tmp_path / "runs" / "256" / "ns-seed0" / "summary.json").unlink()
    resumed = _run("static_vs_ns_experiment.py", *args, cwd=tmp_path)
    assert "reusing the trained policy" in resumed.stdout and "scored" not in resumed.stdout
