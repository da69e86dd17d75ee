"""The cicrl-bench command line, in-process through main() and once through a subprocess."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from support import TINY_MODULE_ID, TinyOracle

from cicrl_bench.cli import main
from cicrl_bench.evaluation import EvaluationResult, RandomAgent, evaluate

TESTS_DIR = Path(__file__).resolve().parent
ROOT = TESTS_DIR.parent


def tiny_oracle_factory(observation_space, action_space):
    """A ``module:factory`` agent for ``--agent``."""
    return TinyOracle()


def test_list_names_envs_schedules_and_levels(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "CICRL/XLand-NS-v0" in out and "schedule=ab_loop" in out
    assert "Schedules:" in out and "sawtooth" in out
    assert "Levels" in out


def _evaluate_args(out, *extra):
    return [
        "evaluate",
        "--env",
        TINY_MODULE_ID,
        "--lifetimes",
        "5",
        "--seed",
        "3",
        "--out",
        str(out),
        "--quiet",
        *extra,
    ]


def test_evaluate_writes_the_same_result_as_the_api(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(_evaluate_args(out, "--env-kwargs", '{"episodes": 4}', "--num-envs", "2")) == 0
    printed = capsys.readouterr().out
    assert "Δ_Adapt" in printed and "5 lifetimes x 4 episodes" in printed
    from gymnasium import spaces

    expected = evaluate(
        RandomAgent(spaces.Discrete(3)),
        TINY_MODULE_ID,
        num_lifetimes=5,
        seed=3,
        env_kwargs={"episodes": 4},
        progress=False,
    )
    assert EvaluationResult.load(out) == expected


def test_evaluate_with_workers_and_a_factory_agent(tmp_path):
    serial, sharded = tmp_path / "s.json", tmp_path / "w.json"
    agent = ["--agent", "test_cli:tiny_oracle_factory"]
    assert main(_evaluate_args(serial, *agent)) == 0
    assert main(_evaluate_args(sharded, *agent, "--workers", "2")) == 0
    result = EvaluationResult.load(sharded)
    assert result == EvaluationResult.load(serial)
    assert result.metadata["agent"] == "TinyOracle" and (result.returns == 1.0).all()


def test_report_prints_intervals_and_writes_pngs(tmp_path, capsys):
    results = tmp_path / "r.json"
    assert main(_evaluate_args(results)) == 0
    capsys.readouterr()
    assert main(["report", str(results), "--out-dir", str(tmp_path / "plots"), "--n-boot", "50"]) == 0
    out = capsys.readouterr().out
    assert "95% bootstrap CI" in out and "[" in out
    for name in ("mean_return.png", "phase_delta.png"):
        with Image.open(tmp_path / "plots" / name) as img:
            assert img.format == "PNG" and img.width > 100


def test_render_writes_an_animated_gif(tmp_path):
    gif = tmp_path / "life.gif"
    assert main(["render", TINY_MODULE_ID, "--seed", "1", "--out", str(gif), "--episodes", "2"]) == 0
    with Image.open(gif) as img:
        assert img.format == "GIF" and img.n_frames >= 2


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["evaluate", "--env", "CICRL/NoSuch-v0", "--lifetimes", "1", "--out", "x.json"], "unknown env id"),
        (
            ["evaluate", "--env", TINY_MODULE_ID, "--agent", "bogus", "--lifetimes", "1", "--out", "x.json"],
            "module:factory",
        ),
        (
            ["evaluate", "--env", TINY_MODULE_ID, "--agent", "no_such_mod:f", "--lifetimes", "1", "--out", "x.json"],
            "cannot import",
        ),
        (
            ["evaluate", "--env", TINY_MODULE_ID, "--agent", "test_cli:missing", "--lifetimes", "1", "--out", "x.json"],
            "no attribute",
        ),
        (["report", "missing.json"], "missing.json"),
        (
            ["evaluate", "--env", TINY_MODULE_ID, "--agent", "oracle", "--lifetimes", "1", "--out", "x.json"],
            "not an XLand env",
        ),
    ],
)
def test_bad_arguments_fail_with_a_message(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--env", TINY_MODULE_ID, "--lifetimes", "0", "--out", "x.json"],
        ["evaluate", "--env", TINY_MODULE_ID, "--lifetimes", "1", "--out", "x.json", "--env-kwargs", "[1]"],
        ["frobnicate"],
    ],
)
def test_malformed_command_lines_exit_with_usage(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert "usage" in capsys.readouterr().err


def test_subprocess_evaluate_then_report(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(TESTS_DIR)]))
    results = tmp_path / "r.json"
    run = subprocess.run(
        [sys.executable, "-m", "cicrl_bench.cli", *_evaluate_args(results)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "Seq-Return" in run.stdout
    run = subprocess.run(
        [sys.executable, "-m", "cicrl_bench.cli", "report", str(results), "--n-boot", "20"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "mean_return.png").is_file() and (tmp_path / "phase_delta.png").is_file()
    assert np.isfinite(EvaluationResult.load(results).returns).all()


def test_evaluate_with_the_xland_oracle(tmp_path, capsys):
    out = tmp_path / "oracle.json"
    argv = ["evaluate", "--agent", "oracle", "--env", "CICRL/XLand-ABLoop-v0", "--lifetimes", "2", "--quiet"]
    assert main([*argv, "--env-kwargs", '{"episodes": 4, "split": "test"}', "--out", str(out)]) == 0
    result = EvaluationResult.load(out)
    assert result.metadata["agent"] == "xland-oracle" and result.returns.shape == (2, 4)
