"""Test-session set-up: the package's IDs and the tiny test env are registered once, here.

Shared helpers live in ``support.py`` (an importable module, so worker processes can rebuild the
tiny env by name); subprocesses started by tests find it through ``PYTHONPATH``.
"""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import pytest
import support  # noqa: F401  (registers CICRLTest/Tiny-v0)

import cicrl_bench

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent

# Worker processes (process pools, Dask, the CLI run as a subprocess) import ``support`` too.
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
gym.register_envs(cicrl_bench)


@pytest.fixture
def repo_root() -> Path:
    """The repository root (for tests that run scripts or read shipped files)."""
    return ROOT
