"""The Kinetix-NS level format: shipped levels, error messages, round trips, schema agreement."""

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest

from cicrl_bench.kinetix import level as lv
from cicrl_bench.kinetix.controller_params import CONTROLLER_PARAMS
from cicrl_bench.kinetix.generator import generate_level
from cicrl_bench.resources import levels_dir

EXAMPLE = levels_dir() / "examples" / "example_car.json"
LEVELS = [*sorted((levels_dir() / "kinetix").glob("*.json")), EXAMPLE]
SCHEMA = Path(lv.__file__).with_name("level.schema.json")


def example_dict():
    return json.loads(EXAMPLE.read_text())


@pytest.mark.parametrize("path", LEVELS, ids=[p.stem for p in LEVELS])
def test_shipped_level_loads_and_round_trips(path, tmp_path):
    level = lv.load(path)
    assert level.name == path.stem
    out = tmp_path / path.name
    lv.save(level, out)
    assert lv.load(out) == level
    assert lv.validate(level) == level


def _set(d, path, value):
    *head, last = path
    for k in head:
        d = d[k]
    if value is _DELETE:
        del d[last]
    else:
        d[last] = copy.deepcopy(value)


_DELETE = object()
ARROW = [[-0.5, -0.3], [0.5, -0.3], [0.0, 0.0], [0.5, 0.3], [-0.5, 0.3]]
PENTAGRAM = [[0.0, 0.5], [0.29, -0.4], [-0.48, 0.15], [0.48, 0.15], [-0.29, -0.4]]

BROKEN = [
    (("bodies", 0, "position"), _DELETE, "bodies[0].position: missing required field"),
    (("name",), _DELETE, "name: missing required field"),
    (("bodies", 1, "radius"), "big", "bodies[1].radius: must be a number, got string 'big'"),
    (("bodies", 0, "fixed"), 1, "bodies[0].fixed: must be true or false"),
    (("bodies", 3, "friction"), -1, "bodies[3].friction: must be >= 0, got -1"),
    (("bodies", 0, "density"), -2.0, "bodies[0].density: must be >= 0.01, got -2.0"),
    (("bodies", 2, "density"), 0, "bodies[2].density: must be >= 0.01, got 0"),
    (("bodies", 2, "density"), 1e308, "bodies[2].density: must be <= 100, got 1e+308"),
    (("bodies", 1, "radius"), 0.0, "bodies[1].radius: must be >= 0.01"),
    (("bodies", 1, "radius"), 1e-300, "bodies[1].radius: must be >= 0.01, got 1e-300"),
    (("bodies", 1, "friction"), 1e9, "bodies[1].friction: must be <= 10"),
    (("bodies", 1, "angle"), 1e300, "bodies[1].angle: must be <= 6.28319"),
    (("physics", "motor_power"), 1e300, "physics.motor_power: must be <= 100000"),
    (("physics", "thruster_power"), 1e12, "physics.thruster_power: must be <= 1000"),
    (("physics", "base_friction"), 11, "physics.base_friction: must be <= 10"),
    (("joints", 0, "motor", "power"), 1e-300, "joints[0].motor.power: must be >= 0.01"),
    (("name",), "n" * 65, "name: must have at most 64 characters"),
    (("bodies", 0, "vertices"), ARROW, "bodies[0].vertices: polygon is not convex"),
    (("bodies", 0, "vertices"), PENTAGRAM, "bodies[0].vertices: polygon is self-intersecting"),
    (("bodies", 0, "vertices"), [[0, 0], [1, 0], [2, 0]], "bodies[0].vertices: degenerate polygon"),
    (("bodies", 0, "vertices"), [[0, 0], [1, 0]], "bodies[0].vertices: must have at least 3 entries"),
    (("joints", 0, "b"), "nope", "joints[0].b: no body with id 'nope'"),
    (("thrusters",), [{"body": "ghost", "position": [0, 0], "slot": 0}], "thrusters[0].body: no body with id 'ghost'"),
    (("thrusters",), [{"body": "goal", "position": [0, 0], "slot": 0}], "thrusters[0].body: body 'goal' is fixed"),
    (("bodies", 2, "colour"), "red", "bodies[2].colour: unknown key"),
    (("physics", "gravity"), -1.0, "physics.gravity: must be >= 0"),
    (("joints", 0, "motor", "slot"), 4, "joints[0].motor.slot: must be in 0..3, got 4"),
    (("joints", 0, "motor", "speed"), 0, "joints[0].motor.speed: must be non-zero"),
    (("joints", 1, "limits"), [0.5, 1.0], "joints[1].limits: must satisfy lo <= 0 <= hi"),
    (("bodies", 0, "role"), "purple", "bodies[0].role: must be one of"),
    (("bodies", 3, "role"), "red", "bodies: needs at least one blue body"),
    (("bodies", 1, "id"), "chassis", "bodies[1].id: duplicate id 'chassis'"),
    (("size",), "S", "bodies: must have at most 3 entries, got 4"),
    (("version",), 2, "version: unsupported version 2"),
    (("format",), "other", "format: must be 'cicrl-kinetix-level'"),
    (("description",), "two\nlines", "description: must be one non-empty line"),
    (("solution",), {"actions": [[1, 0, 0, 0, 0, 0]], "controller": "x"}, "solution: must have exactly one of"),
    (("solution", "actions"), [[2, 0, 0, 0, 0, 0]], "solution.actions[0][0]: must be <= 1"),
    (("solution", "actions"), [[0, 0, 0, 0, -0.5, 0]], "solution.actions[0][4]: must be >= 0"),
]


@pytest.mark.parametrize("where, value, message", BROKEN, ids=[m.split(":")[0] for _, _, m in BROKEN])
def test_broken_file_names_file_and_field(tmp_path, where, value, message):
    data = example_dict()
    _set(data, where, value)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(data))
    with pytest.raises(lv.LevelError) as err:
        lv.load(path)
    assert str(err.value).startswith(f"{path}: ")
    assert message in str(err.value)


def test_nan_and_infinity_are_rejected(tmp_path):
    text = EXAMPLE.read_text().replace('"position": [1.2, 0.95]', '"position": [NaN, 0.95]')
    with pytest.raises(ValueError, match=r"x\.json: bodies\[0\]\.position\[0\]: must be finite, got nan"):
        lv.loads(text, source="x.json")
    data = example_dict()
    data["bodies"][0]["angle"] = float("inf")
    with pytest.raises(ValueError, match=r"bodies\[0\]\.angle: must be finite"):
        lv.loads(json.dumps(data), source="y.json")


def test_integers_too_large_for_a_float_are_rejected():
    data = example_dict()
    data["bodies"][0]["position"] = [10**400, 0.95]
    with pytest.raises(lv.LevelError, match=r"^z\.json: bodies\[0\]\.position\[0\]: must be finite, got an integer"):
        lv.loads(json.dumps(data), source="z.json")
    data = example_dict()
    data["solution"] = {"controller": "cycle", "params": {"actions": [[0] * 6], "hold": -(10**400)}}
    with pytest.raises(lv.LevelError, match=r"^z\.json: solution\.params\.hold: must be in 1\.\.256, got an integer"):
        lv.loads(json.dumps(data), source="z.json")


@pytest.mark.parametrize(
    "old, new, field",
    [
        ('"size": "M"', '"size": "M", "size": "L"', "size"),
        ('"id": "chassis"', '"id": "chassis", "id": "other"', "bodies[0].id"),
        ('"motor": {"slot": 0,', '"motor": {"slot": 0, "slot": 3,', "joints[0].motor.slot"),
        (
            '{"actions": [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]], "repeat": 256}',
            '{"controller": "constant", "params": {"action": [0, 0, 0, 0, 0, 0], "action": [1, 0, 0, 0, 0, 0]}}',
            "solution.params.action",
        ),
    ],
    ids=["top", "body", "motor", "params"],
)
def test_repeated_keys_are_rejected_with_their_path(old, new, field):
    text = EXAMPLE.read_text()
    assert old in text
    with pytest.raises(lv.LevelError, match=rf"^k\.json: {re.escape(field)}: duplicate key"):
        lv.loads(text.replace(old, new, 1), source="k.json")


MAZE = levels_dir() / "kinetix" / "maze.json"


def _with_params(update, drop=()):
    data = json.loads(MAZE.read_text())
    data["solution"]["params"].update(update)
    for key in drop:
        del data["solution"]["params"][key]
    return json.dumps(data)


@pytest.mark.parametrize(
    "update, drop, message",
    [
        ({}, ("hover",), r"solution\.params\.hover: missing required parameter of controller 'follow_path'"),
        ({"speed": "fast"}, (), r"solution\.params\.speed: must be a number, got string 'fast'"),
        ({"speed": [1]}, (), r"solution\.params\.speed: must be a number, got array"),
        ({"speed": 99.0}, (), r"solution\.params\.speed: must be <= 10, got 99\.0"),
        ({"up_slot": 2}, (), r"solution\.params\.up_slot: must be in 0\.\.1, got 2"),
        ({"up_slot": 0.5}, (), r"solution\.params\.up_slot: must be an integer, got number 0\.5"),
        ({"up_slot": True}, (), r"solution\.params\.up_slot: must be an integer, got boolean True"),
        ({"body": "ghost"}, (), r"solution\.params\.body: no body with id 'ghost'"),
        ({"body": 7}, (), r"solution\.params\.body: must be a string, got number 7"),
        ({"path": [[1.0, 2.0], [0.5, 1.0]]}, (), r"solution\.params\.path\[1\]\[0\]: x must increase"),
        ({"path": [[1.0, 2.0], [2.0, "x"]]}, (), r"solution\.params\.path\[1\]\[1\]: must be a number"),
        ({"path": [[1.0, 2.0]]}, (), r"solution\.params\.path: must have at least 2 entries"),
        ({"path": {"x": 1}}, (), r"solution\.params\.path: must be an array, got object"),
        ({"gain": 1.0}, (), r"solution\.params\.gain: unknown key \(allowed: body, hover, path"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_controller_params_are_checked_at_load_with_their_field_path(update, drop, message):
    with pytest.raises(lv.LevelError, match=rf"^m\.json: {message}"):
        lv.loads(_with_params(update, drop), source="m.json")


def test_solution_controller_is_checked_at_load(tmp_path):
    data = example_dict()
    data["solution"] = {"controller": "no_such_controller"}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(data))
    with pytest.raises(lv.LevelError, match=rf"^{re.escape(str(path))}: solution\.controller: unknown controller"):
        lv.load(path)
    data["solution"] = {"controller": "cycle", "params": {"actions": [[0, 0, 0, 0, 0, 0]], "hold": 0}}
    path.write_text(json.dumps(data))
    with pytest.raises(lv.LevelError, match=rf"^{re.escape(str(path))}: solution\.params\.hold: must be in 1\.\.256"):
        lv.load(path)
    data["solution"] = {"controller": "constant", "params": {"action": [0, 0, 0, 0, 2, 0]}}
    path.write_text(json.dumps(data))
    with pytest.raises(lv.LevelError, match=r"solution\.params\.action\[4\]: must be <= 1, got 2"):
        lv.load(path)


def test_controller_defaults_are_filled_in_and_round_trip(tmp_path):
    level = lv.load(MAZE)
    assert set(level.solution.params) == set(CONTROLLER_PARAMS["follow_path"])
    lv.save(level, tmp_path / "maze.json")
    assert lv.load(tmp_path / "maze.json") == level
    data = example_dict()
    data["solution"] = {
        "controller": "hover",
        "params": {"body": "chassis", "left_slot": 0, "right_slot": 1, "target_x": 2.5, "thrust": 0.5},
    }
    hover = lv.loads(json.dumps(data)).solution.params
    assert hover["angle_gain"] == CONTROLLER_PARAMS["hover"]["angle_gain"].default


def test_every_declared_controller_has_a_policy_and_every_policy_a_declaration():
    from cicrl_bench.kinetix.controller_params import KINDS
    from cicrl_bench.kinetix.controllers import CONTROLLERS

    assert set(CONTROLLERS) == set(CONTROLLER_PARAMS)
    assert {p.kind for params in CONTROLLER_PARAMS.values() for p in params.values()} <= set(KINDS)


def test_green_and_blue_may_not_be_joined():
    data = example_dict()
    data["joints"][0]["b"] = "goal"
    with pytest.raises(lv.LevelError, match="green body 'chassis' and blue body 'goal' are joined"):
        lv.loads(json.dumps(data), source="j.json")


def test_invalid_json_and_missing_file(tmp_path):
    with pytest.raises(lv.LevelError, match=r"bad\.json: invalid JSON at line 1"):
        lv.loads("{oops", source="bad.json")
    with pytest.raises(lv.LevelError, match="cannot read level file"):
        lv.load(tmp_path / "missing.json")


def test_defaults_are_filled_and_written_out():
    data = example_dict()
    for key in ("walls", "physics", "thrusters", "solution"):
        data.pop(key)
    level = lv.loads(json.dumps(data))
    assert level.walls == lv.WALLS and level.physics == lv.GlobalPhysics() and level.solution is None
    written = json.loads(lv.dumps(level))
    assert written["physics"]["gravity"] == 9.81 and written["bodies"][0]["restitution"] == 0.0
    assert lv.loads(lv.dumps(level)) == level


def test_validate_rejects_a_bad_level_built_in_code():
    level = lv.load(EXAMPLE)
    bad = lv.Level(**{**level.__dict__, "thrusters": (lv.Thruster(body="chassis", position=(0, 0), slot=2),)})
    with pytest.raises(lv.LevelError, match=r"code: thrusters\[0\]\.slot: must be in 0\.\.1, got 2"):
        lv.validate(bad, "code")


@pytest.mark.parametrize("size", ["S", "M", "L"])
def test_generated_levels_validate_and_round_trip(size, tmp_path):
    rng = np.random.default_rng(3)
    for k in range(3):
        level = generate_level(rng, size)
        caps = lv.SIZE_CAPS[size]
        assert len(level.bodies) <= caps[0] and len(level.joints) <= caps[1] and len(level.thrusters) <= caps[2]
        assert {"green", "blue"} <= {b.role for b in level.bodies}
        assert level.joints or level.thrusters  # always something to control
        lv.save(level, tmp_path / f"{size}{k}.json")
        assert lv.load(tmp_path / f"{size}{k}.json") == level


def test_generator_is_deterministic():
    for size in ("S", "M", "L"):
        assert generate_level(np.random.default_rng(11), size) == generate_level(np.random.default_rng(11), size)
    assert generate_level(np.random.default_rng(11)) != generate_level(np.random.default_rng(12))


# seeds whose first accepted level under a 120-step do-nothing check is solved by doing nothing later
@pytest.mark.parametrize("seed, size", [(147, "L"), (164, "S"), (164, "M")])
def test_generated_levels_are_not_solved_by_doing_nothing_and_do_not_interpenetrate(seed, size):
    from cicrl_bench.kinetix.generator import interpenetrating_pairs
    from cicrl_bench.kinetix.physics import PhysicsProfile
    from cicrl_bench.kinetix.simulator import Simulation

    level = generate_level(np.random.default_rng(seed), size)
    sim = Simulation(level, PhysicsProfile(level.physics))
    assert interpenetrating_pairs(sim) == []
    done = success = False
    while not done:
        _, done, success, _ = sim.step(np.zeros(6))
    assert not success


def test_schema_agrees_with_the_loader():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in LEVELS:
        assert not list(validator.iter_errors(json.loads(path.read_text()))), path
        assert not list(validator.iter_errors(lv.to_dict(lv.load(path))))
    structural = [
        b
        for b in BROKEN
        if not any(
            w in b[2]
            for w in (
                "convex",
                "self-inter",
                "degenerate",
                "no body",
                "is fixed",
                "needs at least one",
                "duplicate",
                "at most 3",
                "lo <= 0",
            )
        )
    ]
    for where, value, message in structural:
        data = example_dict()
        _set(data, where, value)
        assert list(validator.iter_errors(data)), message


@pytest.mark.parametrize(
    "text, message",
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"format": ' + "9" * 5000 + "}", "invalid JSON"),
        (b"\xff\xfe\x00binary\x80", "not UTF-8 text"),
        (EXAMPLE.read_text().replace('"version": 1', '"version": 1e400'), "unsupported version"),
        (" " * (lv.MAX_FILE_BYTES + 1), "exceeds"),
    ],
    ids=["deep-nesting", "5000-digit-literal", "binary", "overflowing-float", "too-large"],
)
def test_malformed_text_is_a_level_error_naming_the_file(tmp_path, text, message):
    path = tmp_path / "bad.json"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    with pytest.raises(lv.LevelError, match=rf"^{re.escape(str(path))}: .*{message}"):
        lv.load(path)
    with pytest.raises(lv.LevelError, match=rf"^src: .*{message}"):
        lv.loads(text, source="src")


def test_huge_numbers_anywhere_are_level_errors():
    for where in (("bodies", 0, "position"), ("joints", 0, "anchor"), ("physics", "gravity")):
        for bad in (10**300, -(10**4000), 1e308):
            data = example_dict()
            _set(data, where, [bad, 1.0] if where[-1] in ("position", "anchor") else bad)
            with pytest.raises(lv.LevelError, match=r"^h\.json: "):
                lv.loads(json.dumps(data), source="h.json")


def test_the_reported_crashing_levels_are_refused_at_load():
    """Density 1e308 on motorised bodies aborted the interpreter, on a thruster body gave NaN
    observations, and a circle of radius 1e-300 raised ZeroDivisionError at every reset."""
    data = example_dict()
    for body in data["bodies"][:3]:
        body["density"] = 1e308
    with pytest.raises(lv.LevelError, match=r"bodies\[0\]\.density: must be <= 100"):
        lv.loads(json.dumps(data), source="m.json")
    data = example_dict()
    data["bodies"][1]["radius"] = 1e-300
    with pytest.raises(lv.LevelError, match=r"bodies\[1\]\.radius: must be >= 0\.01"):
        lv.loads(json.dumps(data), source="r.json")
