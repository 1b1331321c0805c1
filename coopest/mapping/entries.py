"""Map entries, their merge (a CRDT) and their fusion per cell (model.md §12): the reference
semantics, in plain numpy, that the fleet's store (coopest.mapping.store) computes
incrementally and that the tests compare it with.

An entry is what one vehicle (its *source*) measured during one visit of one cell: the batch
least-squares sums of its own regression f = θ·φ (model.md §5) over the blocks its estimator
used during the visit, with the weights w = 1/m², bias-compensated and normalised by the
nominal noise variance (model.md §11),

    A = Σ w·(φ² − d)/σ_f²,   b = Σ w·(φ·f − b_c)/σ_f²,   n = number of samples,

the source's residual scale κ at the visit's last block (§11: the ratio of the residuals to the
nominal noise, which absorbs the speed noise's correlation over a block), the times of its
first and last sample, and whether it *claims a change* (its data disagreed with its map's
estimate of the cell, `claim`). Its key is (cell, source, visit start); its estimate θ_k = b/A
has the variance of the source's estimator for these data,

    v_k = κ/A + (ε·θ̄_k)²,      θ̄_k = clip(θ_k, θ1, θ2),

the noise and the estimator's relative model error ε (`estimator.model_sd`), which one visit
carries whatever its information (strong braking on ice piles up information, not accuracy).
An entry is *implausible* when θ_k lies more than 3 noise standard deviations √(κ/A) outside
[θ1, θ2] (no road has that friction): it weighs nothing.

**Merge.** A map is a set of entries with at most one per key. Merging maps keeps, per key,
the entry with more samples; equal counts are decided by the larger A, then b, κ and the claim
(a total order on what a key can hold, so the choice never depends on the order of arrival).
The merge is a join: idempotent, commutative and associative; a key's entry only grows as its
visit goes on, so gossip over any graph, with repeats, delays and store-carry-forward, counts
every sample once.

**Changes.** A cell's *since* is the second newest among its sources' newest claim times (the
visit start of a claiming entry): once two vehicles have claimed a change, the entries of
visits that began before the older of the two claims are superseded (a visit under way when
the road changed holds data of both surfaces). It is a function of the set, so it
does not depend on the order of arrival either.

**Fusion.** At time t the entries k of a cell that are neither superseded nor implausible
combine with weights d_k·ω_k, ω_k = 1/v_k, d_k = 2^(−(t − last_k)/half-life):

    W = Σ d_k ω_k,   θ̂ = Σ d_k ω_k θ_k / W,   Q = Σ d_k ω_k (θ_k − θ̂)²,
    φ = max(1, Q/(K − 1))  (K ≥ 2 entries; 1 otherwise),      sd(θ̂) = √(φ/W),

the random-effects (generalised) least squares over the cell's samples, with the dispersion φ
of the entries around it (Cochran's Q): entries that disagree more than their variances allow
widen the sd. With ε = 0 and a common κ, ω_k ∝ A_k and θ̂ = Σ d_k b_k / Σ d_k A_k, the weighted
batch least squares over every sample of the cell. The cell's information is I = Σ d_k A_k;
it is *known* when I exceeds `map.min_information`. An implausible entry counts no information
either, and neither does one with a negative residual scale κ or with more information than its
n samples can carry (A > n·MAX_INFORMATION_PER_SAMPLE).

**Robust fusion** (model.md §15, `map.trim_sources` = F > 0). Per cell, each source's weighing
entries add up to its weight W_s = Σ d_k ω_k and its estimate θ_s = Σ d_k ω_k θ_k / W_s. With
K such sources, a cell with K < 2F + 1 has no fused estimate (it stays unknown). Otherwise each
source's weight is capped at SOURCE_CAP times the cell's median source weight m (the
(⌊(K − 1)/2⌋ + 1)-th smallest), so no one source holds more than 2/K of the cell's weight; the
F sources farthest from the weighted median of the θ_s (weights the capped ones) are left out,
and the others fuse as above with their capped weights (each of a capped source's entries
scaled by Ŵ_s/W_s). With F > 0 a cell's change also needs F + 2 claiming sources (its *since*
is the (F + 2)-th newest of their newest claims), so F liars cannot supersede a cell.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from coopest.physics.numeric import c_exp2


class Entries(NamedTuple):
    """A set of map entries as a struct of arrays, one element per entry."""

    cell: np.ndarray  # int64 cell id (coopest.mapping.cells)
    source: np.ndarray  # int64 holder id of the vehicle that measured
    start: np.ndarray  # [s] start of the visit
    a: np.ndarray  # A = Σ w·(φ² − d)/σ_f²
    b: np.ndarray  # b = Σ w·(φ·f − b_c)/σ_f²
    kappa: np.ndarray  # κ, the source's residual scale
    n: np.ndarray  # int64 number of samples
    first: np.ndarray  # [s] time of the first sample
    last: np.ndarray  # [s] time of the last sample
    claim: np.ndarray  # bool: the source's data disagreed with its map (a change)


_INT_FIELDS = ("cell", "source", "n")
NOT_SINCE = -np.inf  # the since of a cell with fewer claiming sources than a change needs
# The most information one sample can carry: 7× the largest per-sample information of any
# entry measured in the default experiment (seeds 1, 2, 90 s: 1.5e4; median 0.18).
MAX_INFORMATION_PER_SAMPLE = 1e5
SOURCE_CAP = 1.0  # robust fusion: a source weighs at most this times the median source weight


def entries(**columns) -> Entries:
    """Entries from columns (ints as int64, the claim as bool, the others as float; a missing
    claim is False)."""
    columns.setdefault("claim", np.zeros(len(columns["cell"]), dtype=bool))

    def dtype(name: str):
        return np.int64 if name in _INT_FIELDS else bool if name == "claim" else float

    return Entries(
        **{name: np.asarray(columns[name], dtype=dtype(name)) for name in Entries._fields}
    )


def no_entries() -> Entries:
    return entries(**{name: [] for name in Entries._fields})


def take(e: Entries, index: np.ndarray) -> Entries:
    """The entries at `index` (indices or a boolean mask)."""
    return Entries(*(column[index] for column in e))


def concat(parts: list[Entries]) -> Entries:
    return Entries(*(np.concatenate(columns) for columns in zip(*parts, strict=True)))


def version_order(e: Entries) -> np.ndarray:
    """The order of `e` by key (cell, source, start), and within a key from the entry that
    loses a merge to the one that wins it (samples, then A, b, κ, claim)."""
    return np.lexsort((e.claim, e.kappa, e.b, e.a, e.n, e.start, e.source, e.cell))


def merge(*maps: Entries) -> Entries:
    """The CRDT join of maps: per key the entry with more samples (module docstring), in key
    order."""
    e = concat(list(maps))
    e = take(e, version_order(e))
    same_key = (e.cell[1:] == e.cell[:-1]) & (e.source[1:] == e.source[:-1])
    same_key &= e.start[1:] == e.start[:-1]
    last_of_key = np.append(~same_key, True) if len(e.cell) else np.zeros(0, dtype=bool)
    return take(e, last_of_key)


class FusionModel(NamedTuple):
    """What fusing entries needs besides the entries (model.md §11, §12)."""

    half_life_s: float = 600.0  # decay of an entry's weight, 2^(−age/half-life) [s]
    model_sd: float = 0.02  # ε, the estimator's relative model error
    theta_min: float = 0.8  # the estimator's bounds [θ1, θ2] on θ
    theta_max: float = 20.0
    trim_sources: int = 0  # F: sources left out per cell (robust fusion, model.md §15)

    @property
    def claims_needed(self) -> int:
        """Distinct sources whose claims supersede a cell: F + 2."""
        return self.trim_sources + 2


def entry_weights(
    a: np.ndarray, b: np.ndarray, kappa: np.ndarray, n: np.ndarray, model: FusionModel
) -> tuple[np.ndarray, np.ndarray]:
    """θ_k = b/A and the weight ω_k = 1/v_k of each entry, 0 where it is implausible or has no
    information (module docstring)."""
    a, b, kappa = (np.asarray(x, dtype=float) for x in (a, b, kappa))
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = np.where(a > 0, b / np.where(a > 0, a, 1.0), 0.0)
        noise = np.where(a > 0, kappa / a, np.inf)
        margin = 3.0 * np.sqrt(noise)
        plausible = (theta + margin >= model.theta_min) & (theta - margin <= model.theta_max)
        plausible &= (kappa >= 0) & (a <= np.asarray(n) * MAX_INFORMATION_PER_SAMPLE)
        variance = noise + (model.model_sd * np.clip(theta, model.theta_min, model.theta_max)) ** 2
        omega = np.where((a > 0) & plausible & (variance > 0), 1.0 / variance, 0.0)
    return theta, omega


def pooled(
    w: np.ndarray, t: np.ndarray, u: np.ndarray, count: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """θ̂ and sd(θ̂) from the decay-weighted sums W = Σdω, T = Σdωθ, U = Σdωθ² of a cell's K =
    `count` entries (module docstring); NaN where nothing weighs."""
    w, t, u = (np.asarray(x, dtype=float) for x in (w, t, u))
    with np.errstate(divide="ignore", invalid="ignore"):
        some = w > 0
        theta = np.where(some, t / np.where(some, w, 1.0), np.nan)
        q = np.maximum(u - t * theta, 0.0)  # Σdω(θ_k − θ̂)²
        dispersion = np.where(count > 1, np.maximum(1.0, q / np.maximum(count - 1, 1)), 1.0)
        return theta, np.where(some, np.sqrt(dispersion / np.where(some, w, 1.0)), np.nan)


def decay(t: float, last: np.ndarray, half_life_s: float) -> np.ndarray:
    """d_k = 2^(−(t − last_k)/half-life)."""
    return c_exp2(-(t - np.asarray(last, dtype=float)) / half_life_s)


def since_of_cells(e: Entries, needed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(cells with claims ascending, their since): the `needed`-th newest of the sources'
    newest claim times, NOT_SINCE for a cell claimed by fewer sources (module docstring)."""
    c = take(e, e.claim)
    if not len(c.cell):
        return np.empty(0, dtype=np.int64), np.empty(0)
    order = np.lexsort((c.start, c.source, c.cell))
    c = take(c, order)
    newest = np.append((c.cell[1:] != c.cell[:-1]) | (c.source[1:] != c.source[:-1]), True)
    cell, start = c.cell[newest], c.start[newest]  # each source's newest claim, by cell
    order = np.lexsort((-start, cell))
    cell, start = cell[order], start[order]
    cells, first = np.unique(cell, return_index=True)
    count = np.diff(np.append(first, len(cell)))
    at = np.minimum(first + needed - 1, len(start) - 1)
    return cells, np.where(count >= needed, start[at], NOT_SINCE)


def current(e: Entries, needed: int = 2) -> Entries:
    """The entries of `e` that are not superseded by a change of their cell (a change needs
    claims of `needed` sources)."""
    cells, since = since_of_cells(e, needed)
    at = np.minimum(np.searchsorted(cells, e.cell), max(len(cells) - 1, 0))
    claimed = (cells[at] == e.cell) if len(cells) else np.zeros(len(e.cell), dtype=bool)
    limit = np.where(claimed, since[at] if len(cells) else NOT_SINCE, NOT_SINCE)
    return take(e, e.start >= limit)


class Fused(NamedTuple):
    """The fused estimate of every cell that has current entries (cells ascending)."""

    cell: np.ndarray
    information: np.ndarray  # I = Σ d_k A_k (of the kept sources)
    theta: np.ndarray  # θ̂
    sd: np.ndarray  # sd(θ̂)
    sources: np.ndarray  # distinct sources among the cell's entries
    newest: np.ndarray  # [s] the latest sample time among them
    fusable: np.ndarray  # bool: enough sources to trim (K ≥ 2F + 1; always with F = 0)


ROBUST_SUMS = 5  # I, W, T, U and the count of weighing entries of the kept sources


ROBUST_WORK = ROBUST_SUMS + 3  # robust_cell's scratch per source: its sums, vote, θ_s, distance


@numba.njit(cache=True)
def robust_cell(source, a, w, t, u, count, trim, out, work, order):
    """One cell's robust fusion (module docstring) from its first `count` weighing entries,
    sorted by source: per entry its source and d·A, d·ω, d·ωθ, d·ωθ². Writes (I, W, T, U,
    count) of the kept sources, scaled by their caps, into `out` (zeros when K < 2F + 1) and
    returns whether the cell is fusable. `work` ((count, ROBUST_WORK) floats) and `order` (count
    ints) are scratch space, so that the store can call it for many cells without allocating."""
    out[:] = 0.0
    k = 0
    for i in range(count):  # per source its sums
        if k == 0 or source[i] != source[i - 1]:
            work[k, :] = 0.0
            k += 1
        s = work[k - 1]
        s[0] += a[i]
        s[1] += w[i]
        s[2] += t[i]
        s[3] += u[i]
        s[4] += 1.0
    if k < 2 * trim + 1:
        return False
    for j in range(k):  # the weights in ascending order (insertion sort: k is small)
        order[j] = j
        while j > 0 and work[order[j], 1] < work[order[j - 1], 1]:
            order[j], order[j - 1] = order[j - 1], order[j]
            j -= 1
    median = work[order[(k - 1) // 2], 1]
    cap = SOURCE_CAP * median
    total = 0.0
    for j in range(k):
        work[j, 5] = min(work[j, 1], cap) / median  # the vote: capped ones exactly SOURCE_CAP
        work[j, 6] = work[j, 2] / work[j, 1]  # θ_s
        total += work[j, 5]
    for j in range(k):  # by θ_s ascending, equal θ_s by source (stable: sources ascending)
        order[j] = j
        while j > 0 and work[order[j], 6] < work[order[j - 1], 6]:
            order[j], order[j - 1] = order[j - 1], order[j]
            j -= 1
    theta_median, cumulative = work[order[k - 1], 6], 0.0
    for j in range(k):
        cumulative += work[order[j], 5]
        if 2.0 * cumulative >= total:
            theta_median = work[order[j], 6]
            break
    for j in range(k):
        work[j, 7] = abs(work[j, 6] - theta_median)
    for _ in range(trim):  # the farthest left out (of equals the larger source): distance −1
        far = -1
        for j in range(k):
            if work[j, 7] >= 0 and (far < 0 or work[j, 7] >= work[far, 7]):
                far = j
        work[far, 7] = -1.0
    for j in range(k):
        if work[j, 7] >= 0:
            scale = 1.0 if work[j, 1] <= cap else cap / work[j, 1]
            out[0] += work[j, 0]
            for m in range(1, 4):
                out[m] += scale * work[j, m]
            out[4] += work[j, 4]
    return True


@numba.njit(cache=True)
def _robust_cells(starts, source, a, w, t, u, trim):
    """robust_cell over cells whose entries are the ranges starts[c] … starts[c + 1]."""
    k = len(starts) - 1
    out = np.zeros((k, ROBUST_SUMS))
    fusable = np.zeros(k, dtype=np.bool_)
    work = np.empty((len(source), ROBUST_WORK))
    order = np.empty(len(source), dtype=np.int64)
    for c in range(k):
        at = np.arange(starts[c], starts[c + 1])
        by = at[np.argsort(source[at], kind="mergesort")]
        fusable[c] = robust_cell(source[by], a[by], w[by], t[by], u[by], len(by), trim, out[c],
                                 work, order)  # fmt: skip
    return out, fusable


def fuse(e: Entries, t: float, model: FusionModel) -> Fused:
    """Fuse the current entries of each cell at time t [s] (module docstring)."""
    e = current(e, model.claims_needed)
    e = take(e, np.argsort(e.cell, kind="stable"))
    cells, of_cell = np.unique(e.cell, return_inverse=True)
    d = decay(t, e.last, model.half_life_s)
    theta, omega = entry_weights(e.a, e.b, e.kappa, e.n, model)
    k = len(cells)
    weighs = omega > 0
    parts = (d * e.a * weighs, d * omega, d * omega * theta, d * omega * theta**2)
    if model.trim_sources > 0:
        starts = np.searchsorted(of_cell[weighs], np.arange(k + 1))
        sums, fusable = _robust_cells(starts, e.source[weighs], *(x[weighs] for x in parts),
                                      model.trim_sources)  # fmt: skip
        sums = sums.T
    else:
        sums = [np.bincount(of_cell, x, minlength=k) for x in (*parts, weighs.astype(float))]
        fusable = np.ones(k, dtype=bool)
    theta_hat, sd = pooled(*sums[1:4], sums[4])
    pairs = np.unique(np.column_stack([of_cell, e.source]), axis=0) if k else np.zeros((0, 2))
    newest = np.full(k, -np.inf)
    np.maximum.at(newest, of_cell, e.last)
    return Fused(
        cell=cells,
        information=sums[0],
        theta=theta_hat,
        sd=sd,
        sources=np.bincount(pairs[:, 0].astype(np.int64), minlength=k),
        newest=newest,
        fusable=fusable,
    )
