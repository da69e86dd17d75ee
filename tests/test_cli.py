"""The cicrl-bench command line, in-process through main() and once through a subprocess."""

import importlib.util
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


def test_report_prints_intervals_and_writes_pngs_named_after_the_input(tmp_path, capsys):
    results = tmp_path / "r.json"
    assert main(_evaluate_args(results)) == 0
    capsys.readouterr()
    assert main(["report", str(results), "--out-dir", str(tmp_path / "plots"), "--n-boot", "50"]) == 0
    out = capsys.readouterr().out
    assert "95% stratified bootstrap CI" in out and "success rate" in out and "[" in out
    for name in ("r.mean_return.png", "r.phase_delta.png"):
        with Image.open(tmp_path / "plots" / name) as img:
            assert img.format == "PNG" and img.width > 100


def test_report_without_matplotlib_prints_the_table_and_says_why_there_are_no_plots(tmp_path, capsys, monkeypatch):
    results = tmp_path / "r.json"
    assert main(_evaluate_args(results)) == 0
    capsys.readouterr()
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    assert main(["report", str(results), "--n-boot", "50"]) == 0
    captured = capsys.readouterr()
    assert "95% stratified bootstrap CI" in captured.out and "pip install 'cicrl-bench[plot]'" in captured.err
    assert not list(tmp_path.glob("*.png"))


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
            "'random', 'oracle', 'forgetful', 'adaptive', 'stale' or 'module:factory'",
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


@pytest.mark.slow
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
    assert (tmp_path / "r.mean_return.png").is_file() and (tmp_path / "r.phase_delta.png").is_file()
    assert np.isfinite(EvaluationResult.load(results).returns).all()


def test_evaluate_with_the_xland_oracle(tmp_path, capsys):
    out = tmp_path / "oracle.json"
    argv = ["evaluate", "--agent", "oracle", "--env", "CICRL/XLand-ABLoop-v0", "--lifetimes", "2", "--quiet"]
    assert main([*argv, "--env-kwargs", '{"episodes": 4, "split": "test"}', "--out", str(out)]) == 0
    result = EvaluationResult.load(out)
    assert result.metadata["agent"] == "xland-oracle" and result.returns.shape == (2, 4)


def wrong_signature_factory(observation_space):
    return TinyOracle()


def failing_factory(observation_space, action_space):
    raise RuntimeError("no weights here")


FACTORY_CALLS = []


def counting_factory(observation_space, action_space):
    FACTORY_CALLS.append(1)
    return TinyOracle()


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        ("test_cli:wrong_signature_factory", "--agent test_cli:wrong_signature_factory: the factory must accept"),
        ("test_cli:failing_factory", "--agent test_cli:failing_factory: the factory raised RuntimeError: no weights"),
    ],
)
def test_a_bad_factory_is_named_in_one_line(factory, message, tmp_path, capsys):
    assert main(_evaluate_args(tmp_path / "r.json", "--agent", factory)) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_factories_load_from_the_current_directory(tmp_path, capsys, monkeypatch):
    (tmp_path / "myagent.py").write_text(
        "from support import TinyOracle\n\ndef make_agent(observation_space, action_space):\n    return TinyOracle()\n"
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    monkeypatch.delitem(sys.modules, "myagent", raising=False)
    assert main(_evaluate_args(tmp_path / "r.json", "--agent", "myagent:make_agent")) == 0
    assert (EvaluationResult.load(tmp_path / "r.json").returns == 1.0).all()


def _fails_before_work(argv, capsys, *needles):
    FACTORY_CALLS.clear()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    for needle in needles:
        assert needle in err
    assert not FACTORY_CALLS  # the output was checked before the agent was even built


def test_output_paths_are_checked_before_the_run(tmp_path, capsys):
    agent = ("--agent", "test_cli:counting_factory")
    _fails_before_work(_evaluate_args(tmp_path, *agent), capsys, f"--out {tmp_path}: is a directory")
    blocker = tmp_path / "file.txt"
    blocker.write_text("")
    _fails_before_work(_evaluate_args(blocker / "r.json", *agent), capsys, "cannot write", str(blocker))
    _fails_before_work(_evaluate_args(tmp_path / "no" / "such" / "r.json", *agent), capsys, "cannot write")
    assert not (tmp_path / "no").exists()
    render = ["render", TINY_MODULE_ID, "--agent", "test_cli:counting_factory", "--out", str(tmp_path)]
    _fails_before_work(render, capsys, "is a directory")


def test_a_full_disk_is_one_line_naming_the_path(tmp_path, capsys):
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    assert main(_evaluate_args("/dev/full")) == 2
    err = capsys.readouterr().err
    assert "/dev/full" in err and "No space left" in err and err.count("\n") == 1


def test_report_errors_are_one_line_naming_the_path(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert f"{tmp_path}: is a directory" in capsys.readouterr().err
    results = tmp_path / "r.json"
    assert main(_evaluate_args(results)) == 0
    capsys.readouterr()
    blocker = tmp_path / "file.txt"
    blocker.write_text("")
    assert main(["report", str(results), "--out-dir", str(blocker / "plots")]) == 2
    err = capsys.readouterr().err
    assert "--out-dir" in err and str(blocker) in err and err.count("\n") == 1
    results.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    assert main(["report", str(results)]) == 2
    assert "r.json: not UTF-8" in capsys.readouterr().err


@pytest.mark.parametrize("fps", ["1e-9", "1e9", "nan", "0"])
def test_render_refuses_frame_rates_a_gif_cannot_hold(fps, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["render", TINY_MODULE_ID, "--out", str(tmp_path / "x.gif"), "--fps", fps])
    assert info.value.code == 2 and "--fps" in capsys.readouterr().err
    from cicrl_bench.animation import save_gif

    with pytest.raises(ValueError, match=r"fps must be a finite number >= 0\.01"):
        save_gif([Image.new("RGB", (4, 4))], tmp_path / "x.gif", fps=1e-9)


def test_two_agents_are_compared_and_their_plots_do_not_overwrite(tmp_path, capsys):
    args = ["--lifetimes", "6", "--seed", "0", "--quiet", "--env", TINY_MODULE_ID]
    assert main(["evaluate", *args, "--out", str(tmp_path / "rand.json")]) == 0
    assert (
        main(["evaluate", *args, "--agent", "test_cli:tiny_oracle_factory", "--out", str(tmp_path / "orc.json")]) == 0
    )
    capsys.readouterr()
    assert main(["report", str(tmp_path / "rand.json"), str(tmp_path / "orc.json"), "--n-boot", "50", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "TinyOracle − random, paired on the same lifetimes" in out and "P(TinyOracle > random)" in out
    assert "fewer than 30" in out  # six lifetimes are too few for trustworthy intervals
    assert "0 by construction" in out  # the tiny env never repeats a dynamics
    assert main(["report", str(tmp_path / "rand.json"), "--n-boot", "20", "--quiet"]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == [
        "rand.mean_return.png",
        "rand.phase_delta.png",
        "rand_vs_orc.mean_return.png",
        "rand_vs_orc.phase_delta.png",
    ]


def test_labels_group_runs_and_name_the_baseline(tmp_path, capsys):
    args = ["--lifetimes", "4", "--quiet", "--env", TINY_MODULE_ID]
    for seed in (0, 1):
        assert main(["evaluate", *args, "--seed", str(seed), "--out", str(tmp_path / f"r{seed}.json")]) == 0
    assert main(["evaluate", *args, "--label", "ctx", "--out", str(tmp_path / "c.json")]) == 0
    capsys.readouterr()
    argv = ["report", f"rand={tmp_path / 'r0.json'}", f"rand={tmp_path / 'r1.json'}", str(tmp_path / "c.json")]
    assert main([*argv, "--baseline", "ctx", "--n-boot", "20", "--no-plots", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "rand: 2 runs on 1 task" in out and "ctx: 1 run on 1 task" in out
    assert "rand − ctx, unpaired: different lifetimes" in out  # run r1 met the lifetimes of seeds 1..4
    assert not list(tmp_path.glob("*.png"))


def test_evaluate_says_which_split_it_ran_on_and_what_each_metric_means(tmp_path, capsys):
    assert main(_evaluate_args(tmp_path / "r.json")) == 0
    out = capsys.readouterr().out
    assert "95% stratified bootstrap CI" in out and "What the scores mean:" in out
    for line in ("Δ_Switch      the first episode after", "Δ_Adapt       later episodes", "> 0", "< 0"):
        assert line in out
    xland = ["evaluate", "--env", "CICRL/XLand-NS-v0", "--lifetimes", "2", "--quiet", "--out", str(tmp_path / "x.json")]
    assert main([*xland, "--env-kwargs", '{"episodes": 3}']) == 0
    assert "split 'train': procedural dynamics" in capsys.readouterr().out


def test_built_in_agents_come_from_one_table(tmp_path, capsys, monkeypatch):
    from cicrl_bench.cli import BUILTIN_AGENTS

    assert list(BUILTIN_AGENTS) == ["random", "oracle", "forgetful", "adaptive", "stale"]
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    assert all(f"  {name} " in listing for name in BUILTIN_AGENTS)
    monkeypatch.setitem(sys.modules, "cicrl_bench.xland.incontext", None)  # an installation without it
    argv = ["evaluate", "--env", "CICRL/XLand-NS-v0", "--agent", "stale", "--lifetimes", "1", "--out", "x.json"]
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert "--agent stale needs cicrl_bench.xland.incontext" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["forgetful", "adaptive", "stale"])
def test_scripted_xland_agents_evaluate_by_name(name, tmp_path):
    pytest.importorskip("cicrl_bench.xland.incontext")
    out = tmp_path / f"{name}.json"
    argv = ["evaluate", "--agent", name, "--env", "CICRL/XLand-NS-v0", "--lifetimes", "2", "--quiet"]
    assert main([*argv, "--env-kwargs", '{"episodes": 3, "split": "test"}', "--out", str(out)]) == 0
    assert EvaluationResult.load(out).returns.shape == (2, 3)


def test_version_and_help_with_defaults_and_examples(capsys):
    from cicrl_bench import __version__

    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"cicrl-bench {__version__}"
    for command in ("list", "evaluate", "report", "render"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert f"example:\n  cicrl-bench {command}" in text
        if command != "list":
            assert "(default: " in text
