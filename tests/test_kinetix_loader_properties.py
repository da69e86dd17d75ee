"""Property tests of the Kinetix-NS level loader under random mutations of the shipped levels.

Values, types, deletions, insertions and nesting are mutated anywhere in a level's JSON tree
(and sometimes its text): the loader either loads the result (and then it round-trips and runs)
or raises :class:`~cicrl_bench.kinetix.level.LevelError` naming the file and the field; never
another exception, a hang or a crash. Mutants that load are run in a subprocess, so that a native
crash of the physics engine would be caught rather than kill the test session.
"""

from __future__ import annotations

import copy
import json
import math
import random
import re
import subprocess
import sys
import textwrap
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cicrl_bench.kinetix import level as lv
from cicrl_bench.resources import levels_dir

LEVEL_TEXTS = [p.read_text(encoding="utf-8") for p in sorted((levels_dir() / "kinetix").glob("*.json"))]
ROOT = Path(__file__).resolve().parents[1]
KEYS = ["id", "shape", "vertices", "radius", "position", "angle", "density", "friction", "restitution", "fixed",
        "role", "type", "a", "b", "anchor", "motor", "slot", "speed", "power", "limits", "body", "actions",
        "repeat", "controller", "params", "gravity", "physics", "joints", "thrusters", "solution", "walls",
        "hold", "path", "target_x", "thrust", "bias", "cart", "pole", "x", ""]  # fmt: skip
WORDS = ["", "green", "blue", "red", "polygon", "circle", "revolute", "fixed", "left", "M", "L", "hover", "cycle",
         "constant", "follow_path", "balance_pole", "chassis", "\n", "é" * 70]  # fmt: skip
#: A field path as the loader writes it: ``bodies[3].motor.slot``, ``solution.params.path[1][0]``,
#: ``bodies[0]["odd key"]``.
FIELD_PATH = re.compile(r'^([A-Za-z_]\w*|\["(\\.|[^"\\])*"\])(\[\d+\]|\["(\\.|[^"\\])*"\]|\.[A-Za-z_]\w*)*: ')


#: Stands for a value nested thousands of levels deep, spliced into the text after serialising.
DEEP = "\x00deep\x00"


def random_value(rnd: random.Random, depth: int = 0):
    kind = rnd.randrange(14 if depth < 3 else 11)
    if kind == 0:
        return rnd.choice([None, True, False])
    if kind == 1:
        return rnd.choice([0, -1, 1, 2, 3, 4, 7, 255, 256, 2**31, 2**63, -(2**63), 10**30, 10**400])
    if kind == 2:
        return rnd.choice([0.0, -0.0, 1e-300, 5e-324, 1e-9, 0.5, 1e9, 1e300, 1e308, -1e308, math.pi, -math.tau])
    if kind == 3:
        return rnd.choice([math.nan, math.inf, -math.inf])
    if kind in (4, 5):
        return rnd.uniform(-10.0, 10.0)
    if kind == 6:
        return rnd.choice(WORDS)
    if kind == 7:
        return "x" * rnd.randrange(0, 300)
    if kind == 8:
        return [rnd.uniform(-1, 6), rnd.uniform(-1, 6)]
    if kind == 9:
        return [[0, 0], [1, 0], [0, 1]] if rnd.random() < 0.5 else [0.0] * rnd.randrange(0, 9)
    if kind == 10:
        return rnd.choice([[], {}])
    if kind == 11:
        return [random_value(rnd, depth + 1) for _ in range(rnd.randrange(0, 5))]
    if kind == 12:
        return {rnd.choice(KEYS): random_value(rnd, depth + 1) for _ in range(rnd.randrange(0, 4))}
    return [[random_value(rnd, depth + 1)]]


def paths(root, max_depth=20):
    """Every path (tuple of keys and indices) in ``root`` down to ``max_depth``."""
    stack = [((), root)]
    while stack:
        prefix, node = stack.pop()
        yield prefix
        if len(prefix) < max_depth:
            items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
            stack.extend(((*prefix, k), v) for k, v in items)


def mutate(doc, rnd: random.Random):
    """One random mutation of the JSON tree ``doc`` (in place; returns the new root)."""
    path = rnd.choice(list(paths(doc)))
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    target = parent[path[-1]] if path else doc
    op = rnd.randrange(7)
    if op == 0 and path:  # delete
        del parent[path[-1]]
        return doc
    if op == 1 and isinstance(target, (dict, list)):  # insert
        if isinstance(target, dict):
            target[rnd.choice(KEYS)] = random_value(rnd)
        else:
            item = copy.deepcopy(rnd.choice(target)) if target and rnd.random() < 0.5 else random_value(rnd)
            target.insert(rnd.randrange(len(target) + 1), item)
        return doc
    if op == 2:  # nest (deep nests are written into the text, see mutant_text)
        if rnd.random() < 0.2:
            replacement = DEEP
        else:
            replacement = target
            for _ in range(rnd.choice([1, 2, 50])):
                replacement = [replacement] if rnd.random() < 0.5 else {"x": replacement}
    elif op == 3 and isinstance(target, (int, float)) and not isinstance(target, bool):  # scale a number
        factor = rnd.choice([-1, 0, 1e-300, 1e-3, 0.5, 2, 10, 1e6, 1e300])
        try:
            replacement = target * factor
        except OverflowError:
            replacement = math.inf
    elif op == 4:  # change the type
        shown = str(target)[:50] if isinstance(target, (int, float, str, bool)) or target is None else "[...]"
        replacement = rnd.choice([shown, [target], {"value": target}, not target])
    else:  # any value
        replacement = random_value(rnd)
    if not path:
        return replacement
    parent[path[-1]] = replacement
    return doc


def mutant_text(base: str, rnd: random.Random, n: int) -> str:
    doc = json.loads(base)
    for _ in range(n):
        doc = mutate(doc, rnd)
    text = json.dumps(doc, allow_nan=True)
    depth = rnd.choice([200, 3000, 100_000])
    text = text.replace(json.dumps(DEEP), "[" * depth + "1" + "]" * depth)
    if rnd.random() < 0.05:  # damage the text itself
        i = rnd.randrange(len(text) + 1)
        text = text[:i] + rnd.choice(["", "{", "]", '"', ",", "\\", "\x00", "\ud800"]) + text[i + 1 :]
    return text


def check_loads_or_names_the_field(text: str) -> lv.Level | None:
    try:
        level = lv.loads(text, source="m.json")
    except lv.LevelError as e:
        message = str(e)
        assert message.startswith("m.json: "), message
        rest = message[len("m.json: ") :]
        assert FIELD_PATH.match(rest) or rest.startswith(("invalid JSON", "not UTF-8", "level text", "a level is")), (
            message
        )
        return None
    assert lv.validate(level) == level
    assert lv.loads(lv.dumps(level)) == level
    return level


@settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(base=st.sampled_from(LEVEL_TEXTS), rnd=st.randoms(use_true_random=False), n=st.integers(1, 3))
def test_a_mutated_level_loads_or_raises_a_level_error_naming_the_field(base, rnd, n):
    check_loads_or_names_the_field(mutant_text(base, rnd, n))


RUNNER = textwrap.dedent(
    """
    import sys
    import numpy as np
    from cicrl_bench.kinetix import level as lv
    from cicrl_bench.kinetix.physics import PhysicsProfile, corner_profiles
    from cicrl_bench.kinetix.render import PixelRenderer, SymbolicFeatures
    from cicrl_bench.kinetix.simulator import ACTION_HIGH, ACTION_LOW, Simulation

    corners = corner_profiles()
    for path in sys.argv[1:]:
        level = lv.load(path)
        rng = np.random.default_rng(0)
        for profile in (PhysicsProfile(level.physics), corners[0], corners[63]):
            sim = Simulation(level, profile)
            features, pixels = SymbolicFeatures(sim), PixelRenderer(sim, 32)
            for _ in range(20):
                _, done, _, extra = sim.step(rng.uniform(ACTION_LOW, ACTION_HIGH))
                if extra.get("nonfinite"):
                    break
                assert np.all(np.isfinite(features.features())) and pixels.pixels().shape == (32, 32, 3)
                if done:
                    break
        print("ok", path, flush=True)
    """
)


def test_mutated_levels_that_load_run_in_a_subprocess(tmp_path):
    rnd = random.Random(2024)
    files = []
    for k in range(3000):
        if len(files) == 40:
            break
        text = mutant_text(LEVEL_TEXTS[k % len(LEVEL_TEXTS)], rnd, 1 + k % 2)
        level = check_loads_or_names_the_field(text)
        if level is not None:
            path = tmp_path / f"mutant{k}.json"
            lv.save(level, path)
            files.append(str(path))
    assert len(files) == 40
    out = subprocess.run([sys.executable, "-c", RUNNER, *files], cwd=ROOT, capture_output=True, text=True, timeout=300)
    done = [line.split()[1] for line in out.stdout.splitlines() if line.startswith("ok ")]
    crashed = files[len(done)] if len(done) < len(files) else None
    assert out.returncode == 0, f"exit {out.returncode} while running {crashed}:\n{out.stderr[-2000:]}"
    assert done == files
