"""The outcome of an evaluation: per-episode records, the matrices built from them, the metrics.

Saved as JSON (``result.save(path)``) holding the metadata, the metrics and one record per inner
episode; :meth:`EvaluationResult.load` rebuilds every matrix from the records. Floats are written
with Python's shortest round-tripping repr, so a loaded result equals the saved one exactly.
Undefined metrics (NaN, see :mod:`cicrl_bench.metrics`) are stored as ``null``. Metadata values
that are not JSON types (a :class:`~cicrl_bench.schedules.Schedule` object in ``env_kwargs``) are
stored as their ``repr``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..metrics import METRIC_KEYS, compute_metrics

FORMAT = "cicrl-bench/evaluation"
FORMAT_VERSION = 1


class EpisodeRecord(NamedTuple):
    """One inner episode of one lifetime, as reported by the lifetime env's final-step info."""

    lifetime: int
    episode: int
    dynamics_id: int
    switch: bool
    episode_return: float
    length: int
    success: bool


RECORD_FIELDS = EpisodeRecord._fields
_FIELD_TYPES = (int, int, int, bool, float, int, bool)


def _record(values: Iterable[Any]) -> EpisodeRecord:
    """An :class:`EpisodeRecord` of native Python types; raises on a wrongly typed field."""
    values = list(values)
    if len(values) != len(RECORD_FIELDS):
        raise ValueError(f"a record has {len(RECORD_FIELDS)} fields {RECORD_FIELDS}, got {values!r}")
    out = []
    for name, kind, v in zip(RECORD_FIELDS, _FIELD_TYPES, values):
        if kind is bool:
            ok = isinstance(v, (bool, np.bool_))
        elif kind is int:
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
        else:
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            ok = ok and math.isfinite(v)
        if not ok:
            raise ValueError(
                f"record field {name!r} must be a {'finite float' if kind is float else kind.__name__}, got {v!r}"
            )
        out.append(kind(v))
    return EpisodeRecord(*out)


def _matrices(records: list[EpisodeRecord], num_lifetimes: int) -> dict[str, np.ndarray]:
    by_lifetime: list[list[EpisodeRecord]] = [[] for _ in range(num_lifetimes)]
    for rec in records:
        if not 0 <= rec.lifetime < num_lifetimes:
            raise ValueError(f"record {rec} names lifetime {rec.lifetime}, outside 0..{num_lifetimes - 1}")
        by_lifetime[rec.lifetime].append(rec)
    episodes = len(by_lifetime[0])
    if episodes == 0:
        raise ValueError("lifetime 0 has no episode record")
    for k, recs in enumerate(by_lifetime):
        if [r.episode for r in recs] != list(range(episodes)):
            raise ValueError(
                f"lifetime {k} has episodes {[r.episode for r in recs]}, expected 0..{episodes - 1} like lifetime 0"
            )

    def mat(field: str, dtype) -> np.ndarray:
        return np.array([[getattr(r, field) for r in recs] for recs in by_lifetime], dtype=dtype)

    return {
        "returns": mat("episode_return", np.float64),
        "dynamics": mat("dynamics_id", np.int64),
        "switch_mask": mat("switch", bool),
        "successes": mat("success", bool),
        "lengths": mat("length", np.int64),
    }


class EvaluationResult:
    """Returns ``R[D, E]``, dynamics ``M[D, E]`` and friends of ``D`` lifetimes of ``E`` episodes.

    Attributes: ``returns`` (float64), ``dynamics`` (int64 ``dynamics_id``), ``switch_mask`` (the
    env's ``switch`` info: first episode after a change), ``successes`` (bool), ``lengths``
    (int64 steps), all ``[D, E]`` with row ``k`` the lifetime reset with seed ``seed + k``;
    ``metrics`` (:func:`cicrl_bench.metrics.compute_metrics` of ``returns`` / ``dynamics``);
    ``metadata`` (env id and kwargs, seed, number of lifetimes, package version, agent name);
    ``records`` (the :class:`EpisodeRecord` list, in lifetime then episode order).
    """

    def __init__(self, records: Iterable[EpisodeRecord], metadata: Mapping[str, Any], metrics=None):
        # Normalised to what JSON holds (lists, str keys, repr of other objects), so that a saved
        # and reloaded result compares equal to this one.
        self.metadata = json.loads(json.dumps(dict(metadata), default=repr))
        num = self.metadata.get("num_lifetimes")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ValueError(f"metadata['num_lifetimes'] must be a positive int, got {num!r}")
        self.records = sorted((_record(r) for r in records), key=lambda r: (r.lifetime, r.episode))
        mats = _matrices(self.records, num)
        self.returns = mats["returns"]
        self.dynamics = mats["dynamics"]
        self.switch_mask = mats["switch_mask"]
        self.successes = mats["successes"]
        self.lengths = mats["lengths"]
        self.metrics = dict(metrics) if metrics is not None else compute_metrics(self.returns, self.dynamics)

    @property
    def num_lifetimes(self) -> int:
        return self.returns.shape[0]

    @property
    def episodes(self) -> int:
        return self.returns.shape[1]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EvaluationResult):
            return NotImplemented
        return (
            self.metadata == other.metadata
            and self.records == other.records
            and _same_metrics(self.metrics, other.metrics)
        )

    __hash__ = None  # mutable arrays inside

    def __repr__(self) -> str:
        return (
            f"EvaluationResult(env_id={self.metadata.get('env_id')!r}, lifetimes={self.num_lifetimes}, "
            f"episodes={self.episodes}, metrics={self.metrics})"
        )

    # -- persistence ---------------------------------------------------------------------------
    def to_json_dict(self) -> dict[str, Any]:
        """The JSON document :meth:`save` writes."""
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "metadata": self.metadata,
            "metrics": {k: (None if math.isnan(v) else v) for k, v in self.metrics.items()},
            "record_fields": list(RECORD_FIELDS),
            "records": [list(r) for r in self.records],
        }

    def save(self, path: str | Path) -> Path:
        """Write the result as JSON to ``path``; return the path."""
        path = Path(path)
        text = json.dumps(self.to_json_dict(), default=repr, allow_nan=False)
        path.write_text(text + "\n", encoding="utf-8")
        return path

    @classmethod
    def load(cls, path: str | Path) -> EvaluationResult:
        """Read a result written by :meth:`save`; errors name the file and the bad field."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
        return cls.from_json_dict(doc, source=str(path))

    @classmethod
    def from_json_dict(cls, doc: Any, source: str = "<dict>") -> EvaluationResult:
        """Rebuild a result from :meth:`to_json_dict` output."""
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ValueError(f"{source}: not a cicrl-bench evaluation result (field 'format')")
        if doc.get("format_version") != FORMAT_VERSION:
            raise ValueError(
                f"{source}: unsupported format_version {doc.get('format_version')!r} "
                f"(this version reads {FORMAT_VERSION})"
            )
        if doc.get("record_fields") != list(RECORD_FIELDS):
            raise ValueError(f"{source}: field 'record_fields' must be {list(RECORD_FIELDS)}")
        metrics = doc.get("metrics")
        if not isinstance(metrics, dict) or set(metrics) != set(METRIC_KEYS):
            raise ValueError(f"{source}: field 'metrics' must map exactly {list(METRIC_KEYS)}")
        records = doc.get("records")
        if not isinstance(records, list) or not all(isinstance(r, list) for r in records):
            raise ValueError(f"{source}: field 'records' must be a list of lists")
        if not isinstance(doc.get("metadata"), dict):
            raise ValueError(f"{source}: field 'metadata' must be an object")
        try:
            return cls(
                records,
                doc.get("metadata"),
                metrics={k: (math.nan if metrics[k] is None else float(metrics[k])) for k in METRIC_KEYS},
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    # -- display -------------------------------------------------------------------------------
    def table(self, ci: Mapping[str, tuple[float, float]] | None = None) -> str:
        """The metrics as an aligned text table, with confidence intervals when ``ci`` is given."""
        return format_metrics(self.metrics, ci)


def _same_metrics(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    if set(a) != set(b):
        return False
    return all((math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a)


METRIC_LABELS = {
    "zs_return": "ZS-Return",
    "seq_return": "Seq-Return",
    "delta_in_context": "Δ_In-Context",
    "delta_switch": "Δ_Switch",
    "delta_adapt": "Δ_Adapt",
}


def format_metrics(metrics: Mapping[str, float], ci: Mapping[str, tuple[float, float]] | None = None) -> str:
    """An aligned table of ``metrics`` (NaN shown as ``n/a``), optionally with ``ci`` intervals."""

    def num(x: float) -> str:
        return "n/a" if math.isnan(x) else f"{x:+.4f}"

    lines = []
    for key in METRIC_KEYS:
        row = f"{METRIC_LABELS[key]:<13} {num(metrics[key]):>8}"
        if ci is not None:
            low, high = ci[key]
            row += f"   [{num(low)}, {num(high)}]"
        lines.append(row)
    return "\n".join(lines)
