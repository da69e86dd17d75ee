"""The built wheel ships the levels/ data and an installed (non-editable) package finds it."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(REPO)]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        pytest.fail(f"building the wheel failed:\n{result.stderr[-2000:]}")
    (path,) = out.glob("cicrl_bench-*.whl")
    return path


@pytest.mark.slow
def test_wheel_contains_levels_and_schema(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.relative_to(REPO).as_posix() for p in (REPO / "levels").rglob("*.json")}
    assert shipped and {f"cicrl_bench/{name}" for name in shipped} <= names
    assert "cicrl_bench/kinetix/level.schema.json" in names


@pytest.mark.slow
def test_installed_package_finds_its_levels(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)], check=True
    )
    code = (
        "import cicrl_bench, cicrl_bench.xland.splits as s; from cicrl_bench.resources import levels_dir; "
        "print(levels_dir()); print(len(s.load_test_split('small')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PYTHONPATH": str(target), "PATH": ""},
        check=True,
    )
    where, count = out.stdout.split()
    assert Path(where) == target / "cicrl_bench" / "levels" and int(count) == 64
