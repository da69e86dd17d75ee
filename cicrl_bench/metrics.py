"""Continual in-context RL metrics over a return matrix ``R[D, E]`` and a dynamics matrix ``M[D, E]``.

Row ``i`` is one lifetime, column ``j`` one inner episode of it; ``R[i, j]`` is that episode's
return and ``M[i, j]`` the integer id of the dynamics in force (the ``dynamics_id`` info of the
lifetime envs). The definitions follow section 4.3 of the CICRL paper:

* **first encounters** ``S``: the coordinates where a lifetime meets a dynamic for the first time
  *in that lifetime*. A dynamic that recurs within a lifetime (the AB loop) has exactly one first
  encounter there, its earliest episode; the same dynamic met in another lifetime is a first
  encounter again, since that lifetime's context has never seen it.
* ``R_ZS(k)``: the mean of ``R`` over the first encounters of dynamic ``k``, across lifetimes.
* **ZS-Return** (``zs_return``): by default (``zs="first_encounter"``) the paper's formula, the mean
  of ``R`` over ``S``. The paper's prose calls it a macro-average over dynamics; ``zs="macro"``
  gives that instead: the mean over dynamics ``k`` of ``R_ZS(k)``. The two agree when every dynamic
  has the same number of first encounters.
* **Seq-Return** (``seq_return``): the mean of all of ``R``.
* **Δ_In-Context** (``delta_in_context``): the mean over all ``(i, j)`` of ``R[i, j] − R_ZS(M[i, j])``.
* **Δ_Switch** (``delta_switch``): the same difference averaged over the switch coordinates ``S'``:
  ``j > 0`` with ``M[i, j] ≠ M[i, j−1]``. Episode 0 is never a switch. A switch into a dynamic not
  yet met in that lifetime is also a first encounter and counts in ``S'``, as the formula says.
* **Δ_Adapt** (``delta_adapt``): the difference averaged over the non-switch coordinates ``A``:
  ``j > 0`` with ``M[i, j] = M[i, j−1]`` (second and later episodes of a phase). Episode 0 opens the
  lifetime's first phase, so it is in neither ``S'`` nor ``A``.

Two consequences of these definitions. Δ_In-Context equals ``Seq − ZS`` (the form appendix C
writes) only when each dynamic's share of all episodes equals its share of first encounters; the
formula above is what is computed. And the first switch into a dynamic that occurs in no other
lifetime is its own zero-shot baseline, so when every phase of every lifetime draws fresh dynamics
(procedural rulesets) Δ_Switch is 0 by construction: it is informative when dynamics recur, within
a lifetime (the AB loop) or across lifetimes (a fixed test set).

``delta_switch`` is NaN when no lifetime ever switches (a static schedule) and ``delta_adapt`` is
NaN when every episode after the first is a switch (domain randomisation): the sets are empty and
the means are undefined. :func:`zero_by_construction` tells when a Δ is 0 whatever the agent does.
Everything else is finite for any finite returns, up to float64's largest values (sums are formed
on returns scaled by a power of two, so ``1e308`` gives ``1e308``, not ``inf``); only a Δ whose
true value lies outside float64's range (returns spanning more than about ``1.8e308``) raises.
Malformed input (complex, boolean or non-numeric returns, a wrong shape) raises ``TypeError`` /
``ValueError`` naming the argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import check_choice, check_float, check_int, is_real, show

METRIC_KEYS = ("zs_return", "seq_return", "delta_in_context", "delta_switch", "delta_adapt")
DELTA_KEYS = ("delta_in_context", "delta_switch", "delta_adapt")
ZS_MODES = ("first_encounter", "macro")

#: Returns whose largest magnitude exceeds this bound divided by the number of cells are scaled
#: by a power of two before summing, so that no sum (of returns or of their differences,
#: bootstrap weights included) can overflow.
_SAFE_SUM = 2.0**1020


def _as_returns(returns) -> np.ndarray:
    try:
        raw = np.asarray(returns)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise ValueError(f"returns must be a 2-D array of real numbers: {exc}") from None
    if raw.dtype.kind == "O":  # Python ints too large for int64, or mixed objects
        bad = next((v for v in raw.ravel() if not is_real(v)), None)
        if bad is not None:
            raise TypeError(f"returns must hold real numbers, got an element {show(bad)}")
        try:
            raw = raw.astype(np.float64)
        except OverflowError:
            raise ValueError("returns holds an integer too large for a float64") from None
    elif raw.dtype.kind not in "iuf":
        raise TypeError(f"returns must hold real numbers (int or float), got dtype {raw.dtype}")
    r = raw.astype(np.float64, copy=False)
    if r.ndim != 2:
        raise ValueError(f"returns must be 2-D [lifetimes, episodes], got shape {r.shape}")
    if r.size == 0:
        raise ValueError(f"returns is empty (shape {r.shape}); need at least one lifetime and one episode")
    bad_at = np.argwhere(~np.isfinite(r))
    if bad_at.size:
        i, j = (int(x) for x in bad_at[0])
        raise ValueError(f"returns[{i}, {j}] = {r[i, j]!r} is not finite ({len(bad_at)} non-finite entries)")
    return r


def _scaled(r: np.ndarray) -> tuple[np.ndarray, int]:
    """``(r × 2**-exp, exp)``, with ``exp`` 0 for ordinary returns.

    Scaling by a power of two is exact and leaves every rounding of the sums unchanged, so the
    metrics of scaled returns, scaled back, equal those of unscaled ones wherever the latter do
    not overflow.
    """
    peak = float(np.max(np.abs(r)))
    if peak <= _SAFE_SUM / r.size:
        return r, 0
    exp = math.frexp(peak)[1]
    return r * math.ldexp(1.0, -exp), exp


def _unscaled(name: str, value: float, exp: int) -> float:
    if exp == 0 or math.isnan(value):
        return value
    try:
        return math.ldexp(value, exp)
    except OverflowError:
        raise ValueError(f"{name} = {value!r} × 2**{exp} lies outside float64's range") from None


def _unscaled_array(name: str, values: np.ndarray, exp: int) -> np.ndarray:
    if exp == 0:
        return values
    with np.errstate(over="ignore"):
        out = np.ldexp(values, exp)
    if np.any(np.isinf(out)):
        raise ValueError(f"{name} lies outside float64's range")
    return out


def _as_dynamics(dynamics, shape: tuple[int, ...]) -> np.ndarray:
    m = np.asarray(dynamics)
    if m.dtype.kind not in "iu":
        raise TypeError(f"dynamics must hold integer dynamics ids, got dtype {m.dtype}")
    if m.shape != shape:
        raise ValueError(f"dynamics has shape {m.shape} but returns has shape {shape}")
    return m


def _as_dynamics_2d(dynamics) -> np.ndarray:
    m = np.asarray(dynamics)
    if m.ndim != 2:
        raise ValueError(f"dynamics must be 2-D [lifetimes, episodes], got shape {m.shape}")
    return _as_dynamics(m, m.shape)


def switch_mask(dynamics) -> np.ndarray:
    """Boolean ``[D, E]`` mask of ``S'``: ``j > 0`` and ``M[i, j] != M[i, j-1]``."""
    m = _as_dynamics_2d(dynamics)
    out = np.zeros(m.shape, dtype=bool)
    out[:, 1:] = m[:, 1:] != m[:, :-1]
    return out


def first_encounter_mask(dynamics) -> np.ndarray:
    """Boolean ``[D, E]`` mask of ``S``: the earliest episode of each dynamic in each lifetime."""
    m = _as_dynamics_2d(dynamics)
    _, codes = np.unique(m, return_inverse=True)
    return _first_encounters(codes.reshape(m.shape))


def _first_encounters(codes: np.ndarray) -> np.ndarray:
    d, e = codes.shape
    n = int(codes.max()) + 1 if codes.size else 1
    keys = np.arange(d, dtype=np.int64)[:, None] * n + codes
    # np.unique reports the first flat (row-major) index of each (lifetime, dynamic) key, which is
    # the earliest episode of that dynamic in that lifetime.
    _, first_flat = np.unique(keys.ravel(), return_index=True)
    out = np.zeros(d * e, dtype=bool)
    out[first_flat] = True
    return out.reshape(d, e)


def phase_position(dynamics) -> np.ndarray:
    """``[D, E]`` int array: 0 for the first episode of a phase, 1 for the second, and so on.

    A phase starts at episode 0 and at every switch (``M[i, j] != M[i, j-1]``).
    """
    sw = switch_mask(dynamics)
    pos = np.zeros(sw.shape, dtype=np.int64)
    for j in range(1, sw.shape[1]):
        pos[:, j] = np.where(sw[:, j], 0, pos[:, j - 1] + 1)
    return pos


def zero_by_construction(dynamics) -> dict[str, bool]:
    """For each Δ metric, whether it is 0 whatever the returns: every episode it averages over is
    the only first encounter of its dynamics across all lifetimes, i.e. its own zero-shot baseline.

    This is Δ_Switch when no dynamics recurs (fresh procedural dynamics every phase, on a training
    split), and every Δ under domain randomisation with fresh dynamics. A metric whose set is empty
    (NaN) is not 0 by construction; it is undefined.
    """
    m = _as_dynamics_2d(dynamics)
    _, codes = np.unique(m, return_inverse=True)
    codes = codes.reshape(m.shape)
    first = _first_encounters(codes)
    encounters = np.bincount(codes[first])
    own_baseline = first & (encounters[codes] == 1)
    sw = switch_mask(m)
    adapt = np.zeros_like(sw)
    adapt[:, 1:] = ~sw[:, 1:]
    sets = {"delta_in_context": np.ones_like(sw), "delta_switch": sw, "delta_adapt": adapt}
    return {k: bool(mask.any() and own_baseline[mask].all()) for k, mask in sets.items()}


@dataclass(frozen=True)
class _Cells:
    """A set of ``(i, j)`` coordinates summarised per (lifetime, dynamic): ``count`` cells of dynamic
    ``code`` in lifetime ``row`` with returns summing to ``total``. Weighted sums of ``R − R_ZS(M)``
    over the set then cost one pass over these groups, not over the whole matrix."""

    row: np.ndarray
    code: np.ndarray
    count: np.ndarray
    total: np.ndarray

    @classmethod
    def of(cls, mask: np.ndarray, codes: np.ndarray, returns: np.ndarray, n_dynamics: int) -> _Cells:
        rows, cols = np.nonzero(mask)
        keys = rows.astype(np.int64) * n_dynamics + codes[rows, cols]
        uniq, inverse = np.unique(keys, return_inverse=True)
        return cls(
            row=uniq // n_dynamics,
            code=uniq % n_dynamics,
            count=np.bincount(inverse, minlength=len(uniq)).astype(np.float64),
            total=np.bincount(inverse, weights=returns[rows, cols], minlength=len(uniq)),
        )

    def gap(self, weights: np.ndarray, zs_k: np.ndarray) -> tuple[float, float]:
        """``(Σ w_i (R_ij − R_ZS(M_ij)), Σ w_i)`` over the set."""
        w = weights[self.row]
        return float(w @ (self.total - self.count * zs_k[self.code])), float(w @ self.count)


@dataclass(frozen=True)
class _Prepared:
    """Row-local quantities of a validated ``(R, M)`` pair, reusable across row weightings."""

    returns: np.ndarray  # float64 [D, E], scaled by 2**-exp
    exp: int  # see _scaled
    codes: np.ndarray  # dense dynamic codes [D, E]
    n_dynamics: int
    fe_rows: np.ndarray  # lifetime index of each first encounter
    fe_codes: np.ndarray  # dynamic code of each first encounter
    fe_returns: np.ndarray  # return of each first encounter
    row_sums: np.ndarray  # R summed over each lifetime
    every: _Cells  # all coordinates
    switch: _Cells  # S'
    adapt: _Cells  # A


def _prepare(returns, dynamics) -> _Prepared:
    r, exp = _scaled(_as_returns(returns))
    m = _as_dynamics(dynamics, r.shape)
    uniq, codes = np.unique(m, return_inverse=True)
    codes = codes.reshape(m.shape)
    n = len(uniq)
    first = _first_encounters(codes)
    rows, cols = np.nonzero(first)
    sw = switch_mask(m)
    adapt = np.zeros_like(sw)
    adapt[:, 1:] = ~sw[:, 1:]
    return _Prepared(
        returns=r,
        exp=exp,
        codes=codes,
        n_dynamics=n,
        fe_rows=rows,
        fe_codes=codes[rows, cols],
        fe_returns=r[rows, cols],
        row_sums=r.sum(axis=1),
        every=_Cells.of(np.ones_like(sw), codes, r, n),
        switch=_Cells.of(sw, codes, r, n),
        adapt=_Cells.of(adapt, codes, r, n),
    )


def _zs_by_code(p: _Prepared, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted per-dynamic zero-shot sums, counts and means (mean 0 where a dynamic is absent)."""
    w = weights[p.fe_rows]
    sums = np.bincount(p.fe_codes, weights=w * p.fe_returns, minlength=p.n_dynamics)
    counts = np.bincount(p.fe_codes, weights=w, minlength=p.n_dynamics)
    means = np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)
    return sums, counts, means


def _scaled_metrics(p: _Prepared, weights: np.ndarray, zs: str) -> dict[str, float]:
    """The five metrics of the scaled returns, lifetime ``i`` counted ``weights[i]`` times."""
    sums, counts, zs_k = _zs_by_code(p, weights)
    zs_return = float(sums.sum() / counts.sum()) if zs == "first_encounter" else float(zs_k[counts > 0].mean())
    n_cells = float(weights.sum()) * p.returns.shape[1]
    gap_all, _ = p.every.gap(weights, zs_k)
    gap_switch, n_switch = p.switch.gap(weights, zs_k)
    gap_adapt, n_adapt = p.adapt.gap(weights, zs_k)
    return {
        "zs_return": zs_return,
        "seq_return": float(weights @ p.row_sums) / n_cells,
        "delta_in_context": gap_all / n_cells,
        "delta_switch": gap_switch / n_switch if n_switch else math.nan,
        "delta_adapt": gap_adapt / n_adapt if n_adapt else math.nan,
    }


def _metrics(p: _Prepared, weights: np.ndarray, zs: str) -> dict[str, float]:
    """The five metrics with lifetime ``i`` counted ``weights[i]`` times (bootstrap resampling)."""
    return {k: _unscaled(k, v, p.exp) for k, v in _scaled_metrics(p, weights, zs).items()}


def _check_zs(zs: str) -> str:
    return check_choice("zs", zs, ZS_MODES)


def compute_metrics(returns, dynamics, *, zs: str = "first_encounter") -> dict[str, float]:
    """ZS-Return, Seq-Return, Δ_In-Context, Δ_Switch and Δ_Adapt of ``R[D, E]`` under ``M[D, E]``.

    Returns a dict with exactly the keys of :data:`METRIC_KEYS`. ``zs`` selects the ZS-Return
    average: ``"first_encounter"`` (default, the paper's formula) or ``"macro"`` (the paper's
    prose); the Δ metrics always use the per-dynamic ``R_ZS(k)``. See the module docstring for the
    exact sets and for when a Δ is NaN.
    """
    _check_zs(zs)
    p = _prepare(returns, dynamics)
    return _metrics(p, np.ones(p.returns.shape[0]), zs)


def zero_shot_by_dynamic(returns, dynamics) -> dict[int, float]:
    """``R_ZS(k)`` for every dynamics id ``k`` in ``M``: mean return over its first encounters."""
    p = _prepare(returns, dynamics)
    _, _, zs_k = _zs_by_code(p, np.ones(p.returns.shape[0]))
    ids = np.unique(np.asarray(dynamics))
    return {int(k): _unscaled(f"R_ZS({int(k)})", float(v), p.exp) for k, v in zip(ids, zs_k)}


def _zs_gap(p: _Prepared, weights: np.ndarray | None = None) -> np.ndarray:
    """``R − R_ZS(M)`` of the scaled returns, ``R_ZS`` under lifetime ``weights`` (default all 1)."""
    _, _, zs_k = _zs_by_code(p, np.ones(p.returns.shape[0]) if weights is None else weights)
    return p.returns - zs_k[p.codes]


def _check_max_len(max_len) -> int | None:
    return None if max_len is None else check_int("max_len", max_len, minimum=1)


def delta_by_phase_episode(returns, dynamics, max_len: int | None = 5) -> np.ndarray:
    """Δ_t within a phase (the CICRL paper's Tables 7/11): ``out[t]`` is the mean of ``R − R_ZS(M)``
    over the episodes that are the ``(t+1)``-th of their phase.

    A phase starts at episode 0 and at each switch. ``max_len`` is the number of positions
    reported (``None``: up to the longest phase). Positions no episode reaches are NaN.
    """
    max_len = _check_max_len(max_len)
    p = _prepare(returns, dynamics)
    pos = phase_position(p.codes)
    longest = int(pos.max()) + 1
    size = longest if max_len is None else max_len
    gap = _zs_gap(p)
    out = np.full(size, np.nan)
    for t in range(min(size, longest)):
        out[t] = gap[pos == t].mean()
    return _unscaled_array("delta_by_phase_episode", out, p.exp)


def phase_episode_counts(dynamics, max_len: int | None = 5) -> np.ndarray:
    """How many episodes are the ``(t+1)``-th of their phase, for ``t < max_len``: the sample size
    behind each entry of :func:`delta_by_phase_episode`."""
    max_len = _check_max_len(max_len)
    pos = phase_position(dynamics)
    counts = np.bincount(pos.ravel())
    size = len(counts) if max_len is None else max_len
    return np.pad(counts, (0, max(0, size - len(counts))))[:size]


def delta_by_episode(returns, dynamics, *, baseline: str = "dynamic") -> np.ndarray:
    """Δ_t by lifetime episode (the CICRL paper's Tables 8/9 report indices 5, 11, 17, 23, i.e.
    Ep 6/12/18/24).

    ``baseline="dynamic"`` (default) averages ``R[:, j] − R_ZS(M[:, j])`` over lifetimes, the
    difference that section 4.3's Δ metrics use; ``baseline="zs"`` gives ``mean(R[:, j]) −
    ZS-Return`` (first-encounter formula), the scalar form appendix C.2.2 writes as ``R_t − ZS``.
    Returns a float array of length ``E``.
    """
    check_choice("baseline", baseline, ("dynamic", "zs"))
    p = _prepare(returns, dynamics)
    if baseline == "dynamic":
        out = _zs_gap(p).mean(axis=0)
    else:
        zs_return = _scaled_metrics(p, np.ones(p.returns.shape[0]), "first_encounter")["zs_return"]
        out = p.returns.mean(axis=0) - zs_return
    return _unscaled_array("delta_by_episode", out, p.exp)


def mean_return_by_episode(returns) -> np.ndarray:
    """Mean return over lifetimes of each inner episode: the adaptation curve, length ``E``."""
    r, exp = _scaled(_as_returns(returns))
    return _unscaled_array("mean_return_by_episode", r.mean(axis=0), exp)


def check_bootstrap_args(n_boot: int, confidence: float, seed: int) -> tuple[int, float, int]:
    """``(n_boot, confidence, seed)`` checked: a positive int, a level in (0, 1), an int >= 0."""
    return (
        check_int("n_boot", n_boot, minimum=1),
        check_float("confidence", confidence, minimum=0.0, maximum=1.0, min_open=True, max_open=True),
        check_int("seed", seed, minimum=0),
    )


def percentile_interval(samples: np.ndarray, confidence: float) -> tuple[float, float]:
    """The central ``confidence`` percentile interval of ``samples`` (NaNs left out; ``(nan, nan)``
    when nothing is left), with numpy's default linear interpolation, as rliable's percentile
    intervals."""
    s = np.asarray(samples, dtype=np.float64)
    s = s[np.isfinite(s)]
    if s.size == 0:
        return (float("nan"), float("nan"))
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(s, [tail, 1.0 - tail])
    return (float(low), float(high))


def bootstrap_ci(
    returns,
    dynamics,
    *,
    n_boot: int = 1000,
    confidence: float = 0.95,
    seed: int = 0,
    zs: str = "first_encounter",
) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap confidence intervals of :func:`compute_metrics`, resampling lifetimes.

    Each of ``n_boot`` replicates draws ``D`` rows with replacement from a generator seeded with
    ``seed`` (so the interval is reproducible) and recomputes every metric on them, ``R_ZS``
    included. Returns ``{metric: (low, high)}``. A replicate where a Δ is undefined (no switch or
    no non-switch episode among the drawn rows) is left out of that metric's interval; a metric
    undefined on every replicate gets ``(nan, nan)``. For several results (training seeds,
    agents) see :mod:`cicrl_bench.compare`.
    """
    _check_zs(zs)
    n_boot, confidence, seed = check_bootstrap_args(n_boot, confidence, seed)
    p = _prepare(returns, dynamics)
    d = p.returns.shape[0]
    rng = np.random.default_rng(seed)
    samples = {k: np.empty(n_boot) for k in METRIC_KEYS}
    for b in range(n_boot):
        weights = np.bincount(rng.integers(0, d, size=d), minlength=d).astype(np.float64)
        for k, v in _scaled_metrics(p, weights, zs).items():
            samples[k][b] = v
    out = {}
    for k, s in samples.items():
        low, high = percentile_interval(s, confidence)
        out[k] = (_unscaled(k, low, p.exp), _unscaled(k, high, p.exp))
    return out
