"""The examples run end to end on a tiny budget (skipped without torch / stable-baselines3)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cicrl_bench.evaluation import EvaluationResult

ROOT = Path(__file__).resolve().parent.parent


def _run(script, *args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Δ_Adapt" in run.stdout
    return run


def test_recurrent_ppo_xland(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "ppo.json"
    _run(
        "recurrent_ppo_xland.py",
        *("--total-timesteps", "64", "--num-envs", "2", "--n-steps", "32", "--lstm-hidden", "16"),
        *("--eval-lifetimes", "2", "--episodes", "2", "--out", str(out)),
        cwd=tmp_path,
    )
    result = EvaluationResult.load(out)
    assert result.returns.shape == (2, 2)
    assert result.metadata["agent"] == "RecurrentPPO"
    assert result.metadata["env_kwargs"] == {"split": "test", "episodes": 2}


def test_sequence_policy_adapter_sharded_equals_serial(tmp_path):
    pytest.importorskip("torch")
    common = ("--lifetimes", "4", "--episodes", "2", "--num-envs", "2")
    _run("sequence_policy_adapter.py", *common, "--out", str(tmp_path / "serial.json"), cwd=tmp_path)
    _run("sequence_policy_adapter.py", *common, "--workers", "2", "--out", str(tmp_path / "sharded.json"), cwd=tmp_path)
    serial = EvaluationResult.load(tmp_path / "serial.json")
    assert serial.returns.shape == (4, 2)
    assert EvaluationResult.load(tmp_path / "sharded.json") == serial
