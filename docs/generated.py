"""Tables of the documentation generated from the package's own data at build time.

Facts that live in code (registered IDs, which schedules fit which domain, the XLand-NS rule and
goal kinds, the Kinetix-NS physics ranges, the per-level validation table) are rendered from it,
so the pages cannot drift from the code. :func:`write_all` writes one Markdown file per table
into ``docs/_generated/``; pages pull them in with MyST's ``include`` directive.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A Markdown pipe table (``|`` inside cells escaped)."""

    def cell(value: object) -> str:
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def env_ids() -> str:
    """Every registered ID with its domain and default schedule."""
    from cicrl_bench.registration import ENV_IDS

    def domain(entry: str) -> str:
        return "XLand-NS" if ".xland." in entry else "Kinetix-NS"

    rows = [(f"`{env_id}`", domain(entry), f"`{kwargs['schedule']}`") for env_id, (entry, kwargs) in ENV_IDS.items()]
    return markdown_table(["ID", "domain", "default schedule"], rows)


def schedule_fit() -> str:
    """Which schedule names each domain accepts (what ``make`` checks)."""
    from cicrl_bench.kinetix.world import KinetixWorld
    from cicrl_bench.schedules import SCHEDULE_NAMES, make_schedule, schedules_for
    from cicrl_bench.xland.world import XLandSource

    xland = set(schedules_for(XLandSource().phase_params))
    kinetix = set(schedules_for(KinetixWorld.phase_params))
    rows = []
    for name in SCHEDULE_NAMES:
        schedule = make_schedule(name)
        rows.append(
            (
                f"`{name}`",
                f"`{schedule!r}`",
                "yes" if name in xland else "no",
                "yes" if name in kinetix else "no",
            )
        )
    return markdown_table(["name", "built with its defaults", "XLand-NS", "Kinetix-NS"], rows)


def _names(indices: Sequence[int], names: Sequence[str]) -> str:
    return ", ".join(names[i] for i in indices) or "—"


def xland_kinds(kinds: Sequence, with_leftover: bool) -> str:
    """One row per rule or goal kind of :mod:`cicrl_bench.xland.semantics`."""
    from cicrl_bench.xland import constants as C

    directions = ("up", "right", "down", "left")
    header = ["id", "name", "category", "checked after", "directions a", "directions b"]
    rows = []
    for spec in kinds:
        row = [
            spec.kind,
            f"`{spec.name}`",
            spec.category.name.lower().replace("_", "-"),
            _names(spec.triggers, C.ACTION_NAMES),
            _names(spec.dirs_a, directions),
            _names(spec.dirs_b, directions),
        ]
        if with_leftover:
            row.append("floor" if spec.leftover is not None else "—")
        rows.append(row)
    return markdown_table(header + (["leftover"] if with_leftover else []), rows)


def xland_presets() -> str:
    """The generator parameters of every preset."""
    from cicrl_bench.xland.generator import PRESETS

    rows = [
        (
            f"`{name}`",
            c.depth,
            c.prune_prob,
            c.num_distractor_rules,
            c.sample_distractor_rules,
            c.num_distractor_objects,
        )
        for name, c in PRESETS.items()
    ]
    header = [
        "preset",
        "depth",
        "prune prob.",
        "distractor rules (max)",
        "count drawn in [0, max]",
        "distractor objects",
    ]
    return markdown_table(header, rows)


def kinetix_physics() -> tuple[str, str]:
    """Table 4 as the code samples it, the motor-speed range and the drift endpoints."""
    from cicrl_bench.kinetix.physics import DRIFT_END, DRIFT_START, MOTOR_SPEED_RANGE, TABLE4, GlobalPhysics

    defaults = GlobalPhysics()
    rows = []
    for name, (dist, a, b, scale) in TABLE4.items():
        drawn = f"U({a:g}, {b:g})" if dist == "u" else f"LogU(ln {a:g}, ln {b:g}) × {scale:g}"
        rows.append((f"`{name}`", drawn, getattr(defaults, name, "—")))
    low, high = MOTOR_SPEED_RANGE
    rows.append(("`motor_speed`", f"U({low:g}, {high:g}) (not in Table 4)", defaults.motor_speed))
    table4 = markdown_table(["parameter", "sampled as", "Jax2D default"], rows)
    drift = markdown_table(
        ["drifting parameter", "α = 0", "α = 1"],
        [(f"`{k}`", f"{DRIFT_START[k]:g}", f"{DRIFT_END[k]:g}") for k in DRIFT_START],
    )
    return table4, drift


def kinetix_levels() -> str:
    """Every shipped test level: size class, category and its one-line description."""
    from cicrl_bench.kinetix.world import level_pool

    rows = [(f"`{lv.name}`", lv.size, lv.category or "", lv.description) for lv in level_pool()]
    rows.sort(key=lambda row: ("SML".index(row[1]), row[0]))
    return markdown_table(["level", "size", "category", "task"], rows)


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def kinetix_validation() -> str:
    """The per-level table of ``scripts/check_kinetix_levels.py --table`` from the stored records.

    Levels whose record is missing or stale (written for another level content, test-physics
    version or drift endpoints) are listed below the table instead of being shown with numbers
    that no longer hold."""
    from cicrl_bench.kinetix.level import load
    from cicrl_bench.kinetix.validity import load_record

    script = _load_script("check_kinetix_levels")
    summaries, stale = {}, []
    for path in sorted(script.LEVEL_DIR.glob("*.json")):
        level = load(path)
        record = load_record(level.name)
        problem = "no record" if record is None else record.stale(level)
        if problem or record is None:
            stale.append(f"`{level.name}`: {problem}")
        else:
            summaries[level.name] = record.summary
    text = script.table(summaries)
    if stale:
        text += (
            "\nNot shown, their stored record does not match the level (rerun "
            "`python scripts/check_kinetix_levels.py --level levels/kinetix/<name>.json --write`): "
            + "; ".join(stale)
            + ".\n"
        )
    return text


def write_all(out_dir: Path) -> list[Path]:
    """Write every generated table into ``out_dir``; return the paths."""
    from cicrl_bench.xland.semantics import GOALS, RULES

    table4, drift = kinetix_physics()
    tables: dict[str, Callable[[], str] | str] = {
        "env_ids": env_ids,
        "schedule_fit": schedule_fit,
        "xland_rules": xland_kinds(RULES, with_leftover=True),
        "xland_goals": xland_kinds(GOALS, with_leftover=False),
        "xland_presets": xland_presets,
        "kinetix_table4": table4,
        "kinetix_drift": drift,
        "kinetix_levels": kinetix_levels,
        "kinetix_validation": kinetix_validation,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in tables.items():
        path = out_dir / f"{name}.md"
        text = make() if callable(make) else make
        if not path.exists() or path.read_text(encoding="utf-8") != text:  # keep Sphinx's cache valid
            path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths
