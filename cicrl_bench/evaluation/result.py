"""The outcome of an evaluation: per-episode records, the matrices built from them, the metrics.

Saved as JSON (``result.save(path)``) in the versioned results format that ``docs/results-format.md``
documents and ``result.schema.json`` (beside this module, :data:`SCHEMA_PATH`) states as a JSON
Schema: the metadata, the metrics and one record per inner episode. :meth:`EvaluationResult.load`
rebuilds every matrix from the records and recomputes the metrics, refusing a file whose stored
metrics disagree. Floats are written with Python's shortest round-tripping repr, so a loaded
result equals the saved one exactly. Undefined metrics (NaN, see :mod:`cicrl_bench.metrics`) are
stored as ``null``. Metadata values that are not JSON types (a
:class:`~cicrl_bench.schedules.Schedule` object in ``env_kwargs``) are stored as their ``repr``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._checks import is_bool, is_int, is_real, show
from ..metrics import METRIC_KEYS, compute_metrics

FORMAT = "cicrl-bench/evaluation"
FORMAT_VERSION = 1
#: The JSON Schema of the results format (shipped in the package).
SCHEMA_PATH = Path(__file__).with_name("result.schema.json")

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
#: Metadata every result carries, with the JSON type of each value.
METADATA_FIELDS: dict[str, str] = {
    "env_id": "string",
    "env_kwargs": "object",
    "seed": "int >= 0",
    "num_lifetimes": "int >= 1",
    "agent": "string",
    "cicrl_bench_version": "string",
}
#: Relative tolerance between stored and recomputed metrics (float summation order may differ
#: across numpy builds; anything larger is a file edited or written by something else).
METRIC_RTOL = 1e-9


class ResultError(ValueError):
    """A results file or document that is not a valid evaluation result; names the file."""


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


def _field(name: str, kind: type, v: Any) -> Any:
    """``v`` as a native ``kind``; ``ValueError`` naming the field when it is not one."""
    if kind is bool:
        if is_bool(v):
            return bool(v)
        raise ValueError(f"record field {name!r} must be a bool, got {show(v)}")
    if kind is int:
        if is_int(v) and INT64_MIN <= v <= INT64_MAX:
            return int(v)
        raise ValueError(f"record field {name!r} must be an int in the int64 range, got {show(v)}")
    if is_real(v):
        try:
            f = float(v)
        except OverflowError:
            f = math.inf
        if math.isfinite(f):
            return f
    raise ValueError(f"record field {name!r} must be a finite float, got {show(v)}")


_FIELD_TYPES = dict(zip(RECORD_FIELDS, (int, int, int, bool, float, int, bool)))


def _record(values: Any) -> EpisodeRecord:
    """An :class:`EpisodeRecord` of native Python types; raises on a wrongly typed field."""
    if not isinstance(values, (list, tuple)) or len(values) != len(RECORD_FIELDS):
        raise ValueError(f"a record must list the fields {RECORD_FIELDS}, got {show(values)}")
    record = EpisodeRecord(*(_field(n, _FIELD_TYPES[n], v) for n, v in zip(RECORD_FIELDS, values)))
    if record.length < 1:
        raise ValueError(f"record field 'length' must be >= 1, got {record.length}")
    return record


def _check_metadata(metadata: Mapping[str, Any]) -> None:
    for key, what in METADATA_FIELDS.items():
        if key not in metadata:
            raise ValueError(f"metadata lacks {key!r} ({what})")
        v = metadata[key]
        ok = {
            "string": isinstance(v, str),
            "object": isinstance(v, dict),
            "int >= 0": is_int(v) and v >= 0,
            "int >= 1": is_int(v) and v >= 1,
        }[what]
        if not ok:
            raise ValueError(f"metadata[{key!r}] must be {'an' if what[0] in 'aeio' else 'a'} {what}, got {show(v)}")
    if "label" in metadata and not isinstance(metadata["label"], str):
        raise ValueError(f"metadata['label'] must be a string, got {show(metadata['label'])}")


def _matrices(records: list[EpisodeRecord], num_lifetimes: int) -> dict[str, np.ndarray]:
    """The ``[D, E]`` matrices of sorted, complete records (every lifetime has episodes ``0..E-1``).

    Sizes are checked against the number of records before anything of size ``num_lifetimes`` is
    allocated, so a tiny document claiming 10**9 lifetimes fails at once.
    """
    n = len(records)
    if n < num_lifetimes:
        raise ValueError(f"num_lifetimes is {num_lifetimes} but there are only {n} episode records")
    lifetimes = np.fromiter((r.lifetime for r in records), dtype=np.int64, count=n)
    if lifetimes.min() < 0 or lifetimes.max() >= num_lifetimes:
        bad = records[int(np.flatnonzero((lifetimes < 0) | (lifetimes >= num_lifetimes))[0])]
        raise ValueError(f"record {tuple(bad)} names lifetime {bad.lifetime}, outside 0..{num_lifetimes - 1}")
    per_lifetime = np.bincount(lifetimes, minlength=num_lifetimes)
    # The most common number of records per lifetime (the larger one on a tie) is the lifetime length.
    frequency = np.bincount(per_lifetime)
    episodes = int(len(frequency) - 1 - np.argmax(frequency[::-1]))
    uneven = np.flatnonzero(per_lifetime != episodes)
    if uneven.size:
        k = int(uneven[0])
        have = [r.episode for r in records if r.lifetime == k]
        raise ValueError(f"lifetime {k} has episodes {show(have)}, expected 0..{episodes - 1} like most lifetimes")
    ep = np.fromiter((r.episode for r in records), dtype=np.int64, count=n).reshape(num_lifetimes, episodes)
    wrong = np.flatnonzero((ep != np.arange(episodes)).any(axis=1))
    if wrong.size:
        k = int(wrong[0])
        raise ValueError(f"lifetime {k} has episodes {show(ep[k].tolist())}, expected 0..{episodes - 1}")

    def mat(field: str, dtype: Any) -> np.ndarray:
        i = RECORD_FIELDS.index(field)
        return np.array([r[i] for r in records], dtype=dtype).reshape(num_lifetimes, episodes)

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
    ``metadata`` (env id and kwargs, seed, number of lifetimes, package version, agent name, and
    any extra keys such as ``label``); ``records`` (the :class:`EpisodeRecord` list, in lifetime
    then episode order).
    """

    def __init__(self, records: Iterable[Any], metadata: Mapping[str, Any]):
        # Normalised to what JSON holds (lists, str keys, repr of other objects), so that a saved
        # and reloaded result compares equal to this one.
        self.metadata = json.loads(json.dumps(dict(metadata), default=repr))
        _check_metadata(self.metadata)
        self.records = sorted((_record(r) for r in records), key=lambda r: (r.lifetime, r.episode))
        mats = _matrices(self.records, self.metadata["num_lifetimes"])
        self.returns = mats["returns"]
        self.dynamics = mats["dynamics"]
        self.switch_mask = mats["switch_mask"]
        self.successes = mats["successes"]
        self.lengths = mats["lengths"]
        self.metrics = compute_metrics(self.returns, self.dynamics)

    @property
    def num_lifetimes(self) -> int:
        return self.returns.shape[0]

    @property
    def episodes(self) -> int:
        return self.returns.shape[1]

    @property
    def success_rate(self) -> float:
        """Share of inner episodes that ended in success."""
        return float(self.successes.mean())

    @property
    def label(self) -> str:
        """``metadata["label"]`` when set, else the agent's name: how comparisons group results."""
        label = self.metadata.get("label")
        return label if isinstance(label, str) and label else str(self.metadata["agent"])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EvaluationResult):
            return NotImplemented
        return (
            self.metadata == other.metadata
            and self.records == other.records
            and _same_metrics(self.metrics, other.metrics)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable arrays inside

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
        """Write the result as JSON to ``path``; return the path.

        A regular file is replaced atomically (written beside it, then renamed), so a full disk or
        an interrupted write never leaves a truncated results file; ``OSError`` names the path.
        """
        path = Path(path)
        text = json.dumps(self.to_json_dict(), default=repr, allow_nan=False) + "\n"
        try:
            if path.exists() and not stat.S_ISREG(path.stat().st_mode):
                if path.is_dir():
                    raise IsADirectoryError(21, "Is a directory", str(path))
                path.write_text(text, encoding="utf-8")  # a device or pipe: written in place
                return path
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    f.write(text)
                os.replace(tmp, path)
            except BaseException:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
                raise
        except OSError as exc:
            if exc.filename is None or exc.filename != str(path):  # name the target, not a temporary file
                raise type(exc)(exc.errno, exc.strerror, str(path)) from exc
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> EvaluationResult:
        """Read a result written by :meth:`save`.

        A file that is not a valid result (not UTF-8, not JSON, nested too deeply, a field of the
        wrong type or out of range, metrics that disagree with the records) raises
        :class:`ResultError` naming the file and the field; an unreadable path raises ``OSError``.
        """
        path = Path(path)
        data = path.read_bytes()
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ResultError(f"{path}: not UTF-8 text (bad byte at offset {exc.start}); not a results file") from None
        try:
            doc = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique_keys)
        except RecursionError:
            raise ResultError(f"{path}: JSON nested too deeply; not a results file") from None
        except ValueError as exc:  # JSONDecodeError, an over-long integer literal, NaN, a duplicate key
            raise ResultError(f"{path}: not valid JSON ({_short(exc)})") from None
        return cls.from_json_dict(doc, source=str(path))

    @classmethod
    def from_json_dict(cls, doc: Any, source: str = "<dict>") -> EvaluationResult:
        """Rebuild a result from :meth:`to_json_dict` output; errors as :meth:`load`'s."""
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ResultError(f"{source}: not a cicrl-bench evaluation result (field 'format' must be {FORMAT!r})")
        version = doc.get("format_version")
        if not is_int(version) or version != FORMAT_VERSION:
            raise ResultError(
                f"{source}: unsupported format_version {show(version)} (this version reads {FORMAT_VERSION})"
            )
        if doc.get("record_fields") != list(RECORD_FIELDS):
            raise ResultError(f"{source}: field 'record_fields' must be {list(RECORD_FIELDS)}")
        metrics = doc.get("metrics")
        if not isinstance(metrics, dict) or set(metrics) != set(METRIC_KEYS):
            raise ResultError(f"{source}: field 'metrics' must map exactly {list(METRIC_KEYS)}")
        for k in METRIC_KEYS:
            if metrics[k] is not None and not is_real(metrics[k]):
                raise ResultError(f"{source}: metrics[{k!r}] must be a number or null, got {show(metrics[k])}")
        records = doc.get("records")
        if not isinstance(records, list):
            raise ResultError(f"{source}: field 'records' must be a list of records")
        metadata = doc.get("metadata")
        if not isinstance(metadata, dict):
            raise ResultError(f"{source}: field 'metadata' must be an object")
        try:
            result = cls(records, metadata)
        except (TypeError, ValueError) as exc:
            raise ResultError(f"{source}: {exc}") from None
        for k in METRIC_KEYS:
            stored, computed = metrics[k], result.metrics[k]
            if not _agree(stored, computed):
                raise ResultError(
                    f"{source}: stored metrics[{k!r}] = {show(stored)} disagrees with {computed!r} "
                    "recomputed from the records"
                )
        return result

    # -- display -------------------------------------------------------------------------------
    def table(self, ci: Mapping[str, tuple[float, float]] | None = None) -> str:
        """The metrics as an aligned text table, with confidence intervals when ``ci`` is given."""
        return format_metrics(self.metrics, ci)


def _agree(stored: Any, computed: float) -> bool:
    if stored is None or math.isnan(computed):
        return stored is None and math.isnan(computed)
    try:
        value = float(stored)
    except OverflowError:
        return False
    return math.isclose(value, computed, rel_tol=METRIC_RTOL, abs_tol=METRIC_RTOL * 1e-3)


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (undefined metrics are stored as null)")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _short(exc: Exception) -> str:
    return show(str(exc))[1:-1] if len(str(exc)) > 200 else str(exc)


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


def format_number(value: float) -> str:
    """A metric value as tables print it: signed, four decimals; ``n/a`` for NaN."""
    return "n/a" if math.isnan(value) else f"{value:+.4f}"


def format_metrics(metrics: Mapping[str, float], ci: Mapping[str, tuple[float, float]] | None = None) -> str:
    """An aligned table of ``metrics`` (NaN shown as ``n/a``), optionally with ``ci`` intervals."""
    lines = []
    for key in METRIC_KEYS:
        row = f"{METRIC_LABELS[key]:<13} {format_number(metrics[key]):>8}"
        if ci is not None:
            low, high = ci[key]
            row += f"   [{format_number(low)}, {format_number(high)}]"
        lines.append(row)
    return "\n".join(lines)
