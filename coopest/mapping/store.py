"""The maps of many holders at once (model.md §12): every vehicle's map, or the cloud's.

A holder's map is a set of entries, at most one version per key (coopest.mapping.entries). The
store keeps every distinct *version* once, as a row, with the set of holders that have it as a
bitset (coopest.mapping.bits), so a version that a thousand vehicles know costs one row and 16
words. Rows carry a version id (`vid`, unique per version, given by whoever made the version);
their key is (source, visit start), a visit lying in one cell.

Delivering versions to holders (`receive`) is the CRDT merge done for all holders at once:
per key, each holder ends with the newest version among the one it had and the ones delivered
to it (versions ordered as in `entries.merge`, then by vid for equal statistics), except a
version of a visit that began before its cell's *since* for that holder: per (holder, cell)
the store keeps the holder's two newest claims of a change from distinct sources, and when
the second newest moves on, the holder forgets the entries of the cell whose visits began
before it (`entries.current`; with trimming, F > 0, it keeps F + 1 claims and the (F + 2)-th
newest is the since). Per row the store also keeps which holders have forwarded it
(`forwarded`), and whether someone gained it recently and may forward it (`waiting`, with the
time `gained_at`).

For what vehicles read every step, the store keeps per (holder, cell) the decay-weighted sums
of the fusion, Σ w·(A, ω, ω·θ, ω·θ²) with w = 2^((last − t_ref)/half-life), and how many
entries it holds there and how many of them weigh: the decay factor of every entry is
w·2^(−(t − t_ref)/half-life), so the sums age without being touched and a cell's fused
estimate is a lookup. Every holding gained or lost updates them; a (holder, cell) left with no
entry is reset to exactly zero. With trimming (model.md §15) a holding gained or lost marks its
(holder, cell) as changed, and when a changed pair is read its robust sums are computed again
from the rows the holder has there (`entries.robust_cell`, the reference's own per-cell rule;
the trim depends only on the set: every entry of a cell ages by the same factor). A pair
nobody reads, such as a cell behind every holder, costs nothing until it is.

Cost. The merge runs in one compiled kernel per delivery (numba): each key's rows are a chain
found through a hash table, each cell's rows a chain too (for forgetting a superseded cell),
and a delivery costs what it changes. Rows live in arrays with spare capacity; a row nobody
holds becomes a tombstone (no holders), and the arrays are compacted only once tombstones are
half of them. The per-holder reference of all this is `entries.merge`, `entries.current` and
`entries.fuse` (tests/unit/test_mapping_store.py compares them).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from coopest.mapping import bits
from coopest.mapping.bits import lowest, position
from coopest.mapping.entries import (
    NOT_SINCE,
    ROBUST_SUMS,
    ROBUST_WORK,
    Entries,
    FusionModel,
    entries,
    entry_weights,
    robust_cell,
    take,
)
from coopest.physics.numeric import c_exp2

_MS = 1000.0  # visit start times enter the key in milliseconds
_REBASE = 256.0  # half-lives after which t_ref moves (2^256 stays far from overflow)
_MIN_ROWS = 1024  # default initial capacity; fewer tombstones are not worth a compaction
STATS = 4  # Σw·A, Σw·ω, Σw·ωθ, Σw·ωθ²
_FIBONACCI = np.uint64(0x9E3779B97F4A7C15)  # multiplicative hashing of the keys
_NOBODY = np.uint64(0)


def visit_keys(source: np.ndarray, start: np.ndarray) -> np.ndarray:
    """int64 key of each visit (source holder id, start time [s] to the millisecond)."""
    source = np.asarray(source, dtype=np.int64)
    ms = np.rint(np.asarray(start, dtype=float) * _MS).astype(np.int64)
    if source.size and (source.min() < 0 or source.max() >= 1 << 31):
        raise ValueError("source holder ids must lie in [0, 2³¹)")
    if ms.size and (ms.min() < 0 or ms.max() >= 1 << 32):
        raise ValueError("visit start times must lie in [0, 2³² ms)")
    return (source << 32) | ms


class _Rows(NamedTuple):
    """The per-row arrays (with spare capacity): an entry, its weight, its bookkeeping."""

    cell: np.ndarray
    source: np.ndarray
    start: np.ndarray
    a: np.ndarray
    b: np.ndarray
    kappa: np.ndarray
    n: np.ndarray
    first: np.ndarray
    last: np.ndarray
    claim: np.ndarray
    theta: np.ndarray  # θ_k = b/A
    omega: np.ndarray  # ω_k = 1/v_k (0: implausible)
    key: np.ndarray
    vid: np.ndarray
    column: np.ndarray  # the cell's column in the per-(holder, cell) arrays
    gained_at: np.ndarray
    waiting: np.ndarray
    dead: np.ndarray
    key_next: np.ndarray  # the next older row of the same key (-1: none)
    column_next: np.ndarray  # the next row of the same cell (-1: none)
    holders: np.ndarray  # (rows, width) uint64
    forwarded: np.ndarray  # (rows, width) uint64


class _Cells(NamedTuple):
    """Per (holder slot, cell column) arrays, and per slot, per column."""

    sums: np.ndarray  # (slots, columns, STATS)
    count: np.ndarray  # (slots, columns) int32: entries held
    weighing: np.ndarray  # (slots, columns) int32: … of which ω > 0
    claim_t: np.ndarray  # (slots, columns, F + 1) newest claims of distinct sources [s], newest
    #                      first (NOT_SINCE: none)
    claim_source: np.ndarray  # (slots, columns, F + 1) their sources (-1: none)
    since: np.ndarray  # (slots, columns) the (F + 2)-th newest claim [s]
    robust: np.ndarray  # (columns, slots, ROBUST_SUMS) robust sums (trimming only; by column:
    #                     _settle writes a cell's holders together)
    changed: np.ndarray  # (columns, width) uint64: per cell the holders (a bitset) whose robust
    #                      sums need computing again
    held: np.ndarray  # (slots,) int64: entries per holder
    column_head: np.ndarray  # (columns,) int64: the newest row of each cell (-1: none)
    column_changed: np.ndarray  # (columns,) bool: some holder's robust sums there changed


def _empty_rows(capacity: int, width: int) -> dict[str, np.ndarray]:
    e = entries(**{name: np.zeros(capacity) for name in Entries._fields})
    return {
        **e._asdict(),
        "theta": np.zeros(capacity),
        "omega": np.zeros(capacity),
        "key": np.zeros(capacity, dtype=np.int64),
        "vid": np.zeros(capacity, dtype=np.int64),
        "column": np.zeros(capacity, dtype=np.int64),
        "gained_at": np.zeros(capacity),
        "waiting": np.zeros(capacity, dtype=bool),
        "dead": np.zeros(capacity, dtype=bool),
        "key_next": np.full(capacity, -1, dtype=np.int64),
        "column_next": np.full(capacity, -1, dtype=np.int64),
        "holders": np.zeros((capacity, width), dtype=np.uint64),
        "forwarded": np.zeros((capacity, width), dtype=np.uint64),
    }


_PER_COLUMN = ("column_head", "column_changed", "changed", "robust")  # by cell, then holder


def _empty_cells(slots: int, columns: int, depth: int) -> dict[str, np.ndarray]:
    """Per (holder, cell) arrays; `depth` claims kept per (holder, cell) (F + 1)."""
    robust_columns = columns if depth > 1 else 0  # F = 0: no robust sums
    return {
        "sums": np.zeros((slots, columns, STATS)),
        "count": np.zeros((slots, columns), dtype=np.int32),
        "weighing": np.zeros((slots, columns), dtype=np.int32),
        "claim_t": np.full((slots, columns, depth), NOT_SINCE),
        "claim_source": np.full((slots, columns, depth), -1, dtype=np.int64),
        "since": np.full((slots, columns), NOT_SINCE),
        "robust": np.zeros((robust_columns, slots, ROBUST_SUMS)),
        "changed": np.zeros((robust_columns, bits.words_for(slots)), dtype=np.uint64),
        "held": np.zeros(slots, dtype=np.int64),
        "column_head": np.full(columns, -1, dtype=np.int64),
        "column_changed": np.zeros(robust_columns, dtype=bool),
    }


def _resized(
    cells: dict[str, np.ndarray], slots: int, columns: int, depth: int
) -> dict[str, np.ndarray]:
    """The per-(holder, cell) arrays with room for `slots` and `columns`, values kept."""
    grown = _empty_cells(slots, columns, depth)
    for name, old in cells.items():
        grown[name][tuple(slice(0, n) for n in old.shape)] = old
    return grown


# ---------------------------------------------------------------------------- kernels


@numba.njit(cache=True, inline="always")
def _decay(last: float, t_ref: float, half_life_s: float) -> float:
    """An entry's decay weight 2^((last − t_ref)/half-life), relative to the store's t_ref
    (model.md §12, fusion with decay: d_k is this times Store.decay_factor(t))."""
    return 2.0 ** ((last - t_ref) / half_life_s)


@numba.njit(cache=True, inline="always")
def _hash(key: int, shift: np.uint64) -> int:
    return np.int64((np.uint64(key) * _FIBONACCI) >> shift)


@numba.njit(cache=True)
def _head(table, shift, keys, key):
    """The table position of `key` and its newest row (-1 when absent: the position is free)."""
    mask = np.int64(len(table) - 1)
    at = _hash(key, shift)
    while table[at] >= 0 and keys[table[at]] != key:
        at = (at + 1) & mask
    return at, table[at]


@numba.njit(cache=True)
def _index_row(r: _Rows, p: _Cells, table, shift, row):
    """Chain row `row` into its key's and its cell's rows."""
    at, head = _head(table, shift, r.key, r.key[row])
    r.key_next[row] = head
    table[at] = row
    column = r.column[row]
    r.column_next[row] = p.column_head[column]
    p.column_head[column] = row


@numba.njit(cache=True)
def _rebuild_index(r: _Rows, p: _Cells, table, shift, size):
    table[:] = -1
    p.column_head[:] = -1
    for row in range(size):
        _index_row(r, p, table, shift, row)


@numba.njit(cache=True)
def _newer(r: _Rows, x, y) -> bool:
    """Whether row x's version wins a merge against row y's (same key): more samples, then
    the larger A, b, κ, the claim, the larger vid."""
    if r.n[x] != r.n[y]:
        return r.n[x] > r.n[y]
    if r.a[x] != r.a[y]:
        return r.a[x] > r.a[y]
    if r.b[x] != r.b[y]:
        return r.b[x] > r.b[y]
    if r.kappa[x] != r.kappa[y]:
        return r.kappa[x] > r.kappa[y]
    if r.claim[x] != r.claim[y]:
        return r.claim[x]
    return r.vid[x] > r.vid[y]


@numba.njit(cache=True)
def _account(r: _Rows, p: _Cells, row, word, mask, sign, t_ref, half_life_s):
    """Add (sign +1) or take away (−1) the holding of `row` by the holders in `mask` (one word
    of the bitsets, number `word`) in their sums. (The kernels' helpers work a word at a time:
    every call passes all of the store's arrays, and their reference counts cost ≈ 0.5 µs.)"""
    column = r.column[row]
    w = sign * _decay(r.last[row], t_ref, half_life_s)
    omega, theta = r.omega[row], r.theta[row]
    bits_left = mask
    while bits_left != _NOBODY:
        low = lowest(bits_left)
        slot = word * 64 + position(low)
        bits_left ^= low
        s = p.sums[slot, column]
        if omega > 0:  # an entry that weighs nothing counts no information either
            s[0] += w * r.a[row]
        s[1] += w * omega
        s[2] += w * omega * theta
        s[3] += w * omega * theta * theta
        p.count[slot, column] += sign
        if omega > 0:
            p.weighing[slot, column] += sign
        p.held[slot] += sign
        if p.count[slot, column] == 0:
            s[:] = 0.0
    if p.changed.shape[0] and omega > 0:
        p.changed[column, word] |= mask
        p.column_changed[column] = True


@numba.njit(cache=True)
def _bury(r: _Rows, state, row):
    """Row `row` is a tombstone when nobody holds it, and alive again when someone does."""
    empty = True
    for w in range(r.holders.shape[1]):
        if r.holders[row, w] != _NOBODY:
            empty = False
    if empty and not r.dead[row]:
        state[1] += 1
        r.waiting[row] = False
    elif not empty and r.dead[row]:
        state[1] -= 1
    r.dead[row] = empty


@numba.njit(cache=True)
def _release(r: _Rows, p: _Cells, state, row, word, mask, t_ref, half_life_s):
    """The holders in `mask` (one word, number `word`) drop row `row`."""
    lost = r.holders[row, word] & mask
    if lost == _NOBODY:
        return
    r.holders[row, word] &= ~lost
    r.forwarded[row, word] &= ~lost
    _account(r, p, row, word, lost, -1.0, t_ref, half_life_s)
    _bury(r, state, row)


@numba.njit(cache=True)
def _push_claim(times, sources, start, source) -> float:
    """Enter a claim by `source` at `start` into one (holder, cell)'s newest-first claims of
    F + 1 distinct sources; returns the claim pushed out of the list (this one, or the oldest
    kept), or NOT_SINCE when the source was already among them (its time grows, it moves up)."""
    depth = len(times)
    at = depth  # where the claim goes in the newest-first list (depth: beyond it)
    for j in range(depth):
        if sources[j] == source:
            at = j
            break
    if at < depth:
        times[at] = max(times[at], start)
        while at > 0 and times[at] > times[at - 1]:
            times[at], times[at - 1] = times[at - 1], times[at]
            sources[at], sources[at - 1] = sources[at - 1], sources[at]
            at -= 1
        return NOT_SINCE
    pushed_out = start
    if start > times[depth - 1]:
        pushed_out = times[depth - 1]
        at = depth - 1
        while at > 0 and start > times[at - 1]:
            times[at], sources[at] = times[at - 1], sources[at - 1]
            at -= 1
        times[at], sources[at] = start, source
    return pushed_out


@numba.njit(cache=True)
def _claim(r: _Rows, p: _Cells, state, word, mask, column, start, source, t_ref, half_life_s):
    """The holders in `mask` (one word, number `word`) learn a claim of a change of cell
    `column` by `source` at `start`; each keeps the newest claims of F + 1 distinct sources,
    and if the newest claim beyond them (the (F + 2)-th newest source's) moves on, it forgets
    the cell's entries whose visits began before it."""
    bits_left = mask
    while bits_left != _NOBODY:
        low = lowest(bits_left)
        slot = word * 64 + position(low)
        bits_left ^= low
        since = _push_claim(p.claim_t[slot, column], p.claim_source[slot, column], start, source)
        if since <= p.since[slot, column]:
            continue
        p.since[slot, column] = since
        row = p.column_head[column]
        while row >= 0:
            if r.start[row] < since and r.holders[row, word] & low != _NOBODY:
                _release(r, p, state, row, word, low, t_ref, half_life_s)
            row = r.column_next[row]


@numba.njit(cache=True)
def _claim_evidence(r: _Rows, p: _Cells, slots, columns, sources, t_ref, half_life_s):
    """Per holder slots[i] in cell column columns[i] (-1: none): the row of the newest claim it
    holds there by a source other than sources[i] (-1: none), and Σw·ω, Σw·ωθ over the rows
    it holds there from visits begun before that claim."""
    claim_row = np.full(len(slots), -1, dtype=np.int64)
    before = np.zeros((len(slots), 2))
    for i in range(len(slots)):
        slot, column = slots[i], columns[i]
        if column < 0 or slot < 0:
            continue
        start, source = NOT_SINCE, -1
        for j in range(p.claim_t.shape[2]):  # newest first
            if (
                p.claim_source[slot, column, j] >= 0
                and p.claim_source[slot, column, j] != sources[i]
            ):
                start, source = p.claim_t[slot, column, j], p.claim_source[slot, column, j]
                break
        if source < 0:
            continue
        word, bit = slot // 64, np.uint64(1) << np.uint64(slot % 64)
        row = p.column_head[column]
        while row >= 0:
            if r.holders[row, word] & bit != _NOBODY:
                if r.source[row] == source and r.start[row] == start:
                    claim_row[i] = row
                elif r.start[row] < start:
                    w = _decay(r.last[row], t_ref, half_life_s)
                    before[i, 0] += w * r.omega[row]
                    before[i, 1] += w * r.omega[row] * r.theta[row]
            row = r.column_next[row]
    return claim_row, before


@numba.njit(cache=True)
def _receive(r, p, table, shift, state, v, vid, theta, omega, key, column, receivers, t,
             t_ref, half_life_s):  # fmt: skip
    """Merge version i (v, vid, …) into the maps of the holders in receivers[i] (module
    docstring); new versions are appended (room made by the caller)."""
    width = receivers.shape[1]
    gain = np.empty(width, dtype=np.uint64)
    for i in range(len(vid)):
        if v.claim[i]:
            for w in range(width):
                if receivers[i, w] != _NOBODY:
                    _claim(r, p, state, w, receivers[i, w], column[i], v.start[i], v.source[i],
                           t_ref, half_life_s)  # fmt: skip
        _, head = _head(table, shift, r.key, key[i])
        target = head
        while target >= 0 and r.vid[target] != vid[i]:
            target = r.key_next[target]
        if target < 0:
            target = state[0]
            state[0] += 1
            r.cell[target], r.source[target], r.start[target] = v.cell[i], v.source[i], v.start[i]
            r.a[target], r.b[target], r.kappa[target] = v.a[i], v.b[i], v.kappa[i]
            r.n[target], r.first[target], r.last[target] = v.n[i], v.first[i], v.last[i]
            r.claim[target] = v.claim[i]
            r.theta[target], r.omega[target] = theta[i], omega[i]
            r.key[target], r.vid[target], r.column[target] = key[i], vid[i], column[i]
            r.waiting[target], r.dead[target], r.gained_at[target] = False, True, t
            r.holders[target, :] = _NOBODY
            r.forwarded[target, :] = _NOBODY
            state[1] += 1  # a tombstone until someone holds it
            _index_row(r, p, table, shift, target)
            head = target
        for w in range(width):
            gain[w] = receivers[i, w] & ~r.holders[target, w]
        other = head
        while other >= 0:
            if other != target and _newer(r, other, target):
                for w in range(width):
                    gain[w] &= ~r.holders[other, w]
            other = r.key_next[other]
        gained = False
        for w in range(width):  # a holder whose cell has changed since does not take it
            word = gain[w]
            while word != _NOBODY:
                low = lowest(word)
                if p.since[w * 64 + position(low), column[i]] > r.start[target]:
                    gain[w] &= ~low
                word ^= low
            gained |= gain[w] != _NOBODY
        if not gained:
            continue
        other = head
        while other >= 0:
            if other != target and not _newer(r, other, target):
                for w in range(width):
                    if r.holders[other, w] & gain[w] != _NOBODY:
                        _release(r, p, state, other, w, gain[w], t_ref, half_life_s)
            other = r.key_next[other]
        for w in range(width):
            if gain[w] != _NOBODY:
                r.holders[target, w] |= gain[w]
                _account(r, p, target, w, gain[w], 1.0, t_ref, half_life_s)
        r.waiting[target] = True
        r.gained_at[target] = t
        _bury(r, state, target)


class _Scratch(NamedTuple):
    """Work space of `_settle_column`, allocated once per settling."""

    rows: np.ndarray  # (rows,) int64: a cell's rows that weigh
    stats: np.ndarray  # (4, rows): their decay-weighted A, ω, ωθ, ωθ²
    place: np.ndarray  # (slots,) int64: a wanted holder's place in the cell's list
    slot_of: np.ndarray  # (slots,) int64: … and back
    words: np.ndarray  # (width,) int64: the words with wanted holders


@numba.njit(cache=True)
def _scratch(r: _Rows, p: _Cells) -> _Scratch:
    slots = p.changed.shape[1] * 64
    return _Scratch(
        np.empty(len(r.source), dtype=np.int64),
        np.empty((4, len(r.source))),
        np.empty(slots, dtype=np.int64),
        np.empty(slots, dtype=np.int64),
        np.empty(p.changed.shape[1], dtype=np.int64),
    )


@numba.njit(cache=True)
def _settle_column(r: _Rows, p: _Cells, column, wanted, t_ref, half_life_s, trim, s: _Scratch):
    """The robust sums of the holders `wanted` ((width,) bitset, all changed) in one cell,
    from the rows each has there (entries.robust_cell). One pass over the cell's rows finds
    the rows of all of them at once; holders with the same rows there get the same sums (the
    trim depends only on the set), so each distinct set is fused once and copied to the
    others."""
    size, row = 0, p.column_head[column]
    while row >= 0:  # the cell's rows that weigh
        if r.omega[row] > 0 and not r.dead[row]:
            s.rows[size] = row
            size += 1
        row = r.column_next[row]
    rows, stats = s.rows[:size], s.stats
    rows = rows[np.argsort(r.source[rows], kind="mergesort")]  # by source, stable
    for i in range(size):
        row = rows[i]
        w = _decay(r.last[row], t_ref, half_life_s)
        stats[0, i], stats[1, i] = w * r.a[row], w * r.omega[row]
        stats[2, i] = stats[1, i] * r.theta[row]
        stats[3, i] = stats[2, i] * r.theta[row]
    k, words = 0, 0
    for word in range(len(wanted)):  # the wanted holders
        bits_left = wanted[word]
        if bits_left != _NOBODY:
            s.words[words] = word
            words += 1
        while bits_left != _NOBODY:
            low = lowest(bits_left)
            s.slot_of[k] = word * 64 + position(low)
            s.place[s.slot_of[k]] = k
            k += 1
            bits_left ^= low
    mine = np.empty((k, size), dtype=np.int64)  # per wanted holder its rows (by source)
    count = np.zeros(k, dtype=np.int64)
    digest = np.zeros(k, dtype=np.uint64)
    for i in range(size):
        for q in range(words):
            word = s.words[q]
            bits_left = r.holders[rows[i], word] & wanted[word]
            while bits_left != _NOBODY:
                low = lowest(bits_left)
                j = s.place[word * 64 + position(low)]
                mine[j, count[j]] = i
                count[j] += 1
                digest[j] += np.uint64(i + 1) * _FIBONACCI
                bits_left ^= low
    held = np.empty((4, size))
    held_source = np.empty(size, dtype=np.int64)
    work = np.empty((size, ROBUST_WORK))
    order = np.empty(size, dtype=np.int64)
    fused = np.empty(k, dtype=np.int64)  # the holders whose sets were fused
    distinct = 0
    for j in range(k):
        same = -1
        for d in range(distinct):
            other = fused[d]
            if digest[other] == digest[j] and count[other] == count[j]:
                m = 0
                while m < count[j] and mine[other, m] == mine[j, m]:
                    m += 1
                if m == count[j]:
                    same = other
                    break
        if same >= 0:
            p.robust[column, s.slot_of[j]] = p.robust[column, s.slot_of[same]]
            continue
        fused[distinct] = j
        distinct += 1
        for m in range(count[j]):
            i = mine[j, m]
            held_source[m] = r.source[rows[i]]
            held[:, m] = stats[:, i]
        robust_cell(held_source, held[0], held[1], held[2], held[3], count[j], trim,
                    p.robust[column, s.slot_of[j]], work, order)  # fmt: skip
    left = _NOBODY
    for word in range(len(wanted)):
        p.changed[column, word] &= ~wanted[word]
        left |= p.changed[column, word]
    p.column_changed[column] = left != _NOBODY


@numba.njit(cache=True)
def _settle(r: _Rows, p: _Cells, columns, t_ref, half_life_s, trim):
    """The robust sums of every changed (holder, cell) of `columns`."""
    scratch = _scratch(r, p)
    for column in columns:
        wanted = p.changed[column].copy()
        _settle_column(r, p, column, wanted, t_ref, half_life_s, trim, scratch)


@numba.njit(cache=True)
def _settle_pairs(r: _Rows, p: _Cells, slots, columns, t_ref, half_life_s, trim):
    """The robust sums of the changed ones of the (holder slots[i], cell columns[i]) pairs
    (columns −1 skipped): the others wait until they are read."""
    wanted = np.zeros((p.changed.shape[0], p.changed.shape[1]), dtype=np.uint64)
    touched = np.empty(len(columns), dtype=np.int64)  # the columns with a wanted holder
    n = 0
    for i in range(len(columns)):
        column = columns[i]
        if column < 0 or not p.column_changed[column]:
            continue
        word, bit = slots[i] // 64, np.uint64(1) << np.uint64(slots[i] % 64)
        if p.changed[column, word] & bit:
            if not wanted[column].any():
                touched[n] = column
                n += 1
            wanted[column, word] |= bit
    scratch = _scratch(r, p)
    for column in touched[:n]:
        _settle_column(r, p, column, wanted[column], t_ref, half_life_s, trim, scratch)


@numba.njit(cache=True)
def _release_rows(r, p, state, rows, masks, t_ref, half_life_s):
    """Row rows[i] loses the holders in masks[i] ((k, width) bitsets)."""
    for i in range(len(rows)):
        for w in range(masks.shape[1]):
            if r.holders[rows[i], w] & masks[i, w] != _NOBODY:
                _release(r, p, state, rows[i], w, masks[i, w], t_ref, half_life_s)


# ---------------------------------------------------------------------------- the store


class Store:
    """Versions with their holders and the per-(holder, cell) fusion sums (module docstring)."""

    def __init__(self, model: FusionModel, slots: int = bits.WORD, rows: int = _MIN_ROWS):
        if not model.half_life_s > 0:
            raise ValueError(f"half-life {model.half_life_s} s: expected > 0")
        self.model = model
        self.half_life_s = float(model.half_life_s)
        self.trim = int(model.trim_sources)
        if self.trim < 0:
            raise ValueError(f"trim_sources {self.trim}: expected ≥ 0")
        self._depth = model.claims_needed - 1  # claims kept per (holder, cell)
        self.t_ref = 0.0
        width = bits.words_for(slots)
        self._state = np.zeros(2, dtype=np.int64)  # rows in use (tombstones included), tombstones
        self._min_rows = rows  # initial capacity, and the least work worth a compaction
        self._rows = _empty_rows(rows, width)
        self._cells = _empty_cells(width * bits.WORD, 0, self._depth)
        self._table = np.full(1, -1, dtype=np.int64)
        self._shift = np.uint64(64)
        self._grow_table(rows)
        self.cells = np.empty(0, dtype=np.int64)  # the cells with a column, in column order
        self._by_cell = np.empty(0, dtype=np.int64)  # columns in ascending cell order
        self._sorted_cells = np.empty(0, dtype=np.int64)  # cells[_by_cell]

    # ------------------------------------------------------------------------ rows

    @property
    def size(self) -> int:
        """Rows in use, tombstones included."""
        return int(self._state[0])

    @property
    def entries(self) -> Entries:
        """The rows' entries (tombstones included: use `live` for what is held)."""
        return Entries(*(self._rows[name][: self.size] for name in Entries._fields))

    def column_of(self, name: str) -> np.ndarray:
        """One per-row array (a field of _Rows)."""
        return self._rows[name][: self.size]

    @property
    def holders(self) -> np.ndarray:
        return self._rows["holders"][: self.size]

    @property
    def vid(self) -> np.ndarray:
        return self._rows["vid"][: self.size]

    @property
    def held(self) -> np.ndarray:
        """Entries per holder slot."""
        return self._cells["held"]

    @property
    def sums(self) -> np.ndarray:
        """(slots, columns, STATS) decay-weighted sums per (holder, cell)."""
        return self._cells["sums"]

    def live(self) -> np.ndarray:
        """The rows someone holds."""
        return np.flatnonzero(~self.column_of("dead"))

    def __len__(self) -> int:
        """Versions held by someone."""
        return self.size - int(self._state[1])

    @property
    def nbytes(self) -> int:
        """Memory of the store's arrays (rows with their spare capacity, bitsets, sums)."""
        arrays = [*self._rows.values(), *self._cells.values(), self._table]
        return int(sum(a.nbytes for a in arrays))

    @property
    def width(self) -> int:
        return self._rows["holders"].shape[1]

    @property
    def capacity(self) -> int:
        """Holder slots 0 … capacity − 1 are available."""
        return self.width * bits.WORD

    def reserve(self, slots: int) -> None:
        """Room for holder slots 0 … slots − 1 (doubling the bitsets when they grow)."""
        if slots <= self.capacity:
            return
        width = max(bits.words_for(slots), 2 * self.width)
        more = width - self.width
        for name in ("holders", "forwarded"):
            pad = np.zeros((len(self._rows[name]), more), dtype=np.uint64)
            self._rows[name] = np.hstack([self._rows[name], pad])
        self._cells = _resized(self._cells, width * bits.WORD, self._columns_room, self._depth)

    @property
    def _columns_room(self) -> int:
        return self._cells["count"].shape[1]

    def _arrays(self) -> tuple[_Rows, _Cells]:
        return _Rows(**self._rows), _Cells(**self._cells)

    # ------------------------------------------------------------------------ cells

    def columns(self, cells: np.ndarray, add: bool = False) -> np.ndarray:
        """The column of each cell in the per-(holder, cell) arrays (-1 for a cell without
        one, unless `add`)."""
        cells = np.asarray(cells, dtype=np.int64)
        found = self._lookup(cells)
        if add and np.any(found < 0):
            new = np.unique(cells[found < 0])
            self.cells = np.concatenate([self.cells, new])
            self._by_cell = np.argsort(self.cells, kind="stable")
            self._sorted_cells = self.cells[self._by_cell]
            room = self._columns_room
            if len(self.cells) > room:  # double the columns
                columns = max(2 * room, len(self.cells))
                self._cells = _resized(self._cells, self.capacity, columns, self._depth)
            found = self._lookup(cells)
        return found

    def _lookup(self, cells: np.ndarray) -> np.ndarray:
        if not len(self.cells):
            return np.full(len(cells), -1, dtype=np.int64)
        at = np.minimum(np.searchsorted(self._sorted_cells, cells), len(self.cells) - 1)
        return np.where(self._sorted_cells[at] == cells, self._by_cell[at], -1)

    def sorted_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """(cells ascending, their columns)."""
        return self._sorted_cells, self._by_cell

    def decay_factor(self, t: float) -> float:
        """2^(−(t − t_ref)/half-life): the sums times this are Σ d_k·(A, ω, ωθ, ωθ²) at t."""
        return float(c_exp2(-(t - self.t_ref) / self.half_life_s))

    def rebase(self, t: float) -> None:
        """Move t_ref to t once it is _REBASE half-lives behind (the sums stay exact up to
        rounding: they are scaled by the same factor as every weight)."""
        if (t - self.t_ref) / self.half_life_s > _REBASE:
            factor = self.decay_factor(t)
            self._cells["sums"] *= factor
            self._cells["robust"][..., :STATS] *= factor
            self.t_ref = float(t)

    # ------------------------------------------------------------------------ merge

    def receive(
        self, versions: Entries, vid: np.ndarray, receivers: np.ndarray, t: float = 0.0
    ) -> None:
        """Deliver version i (distinct `vid`s) to the holders in receivers[i] ((k, width)
        bitsets) at time t [s]: the CRDT merge for every holder at once (module docstring)."""
        some = receivers.any(axis=1)
        if not some.any():
            return
        versions, vid = take(versions, some), np.asarray(vid, dtype=np.int64)[some]
        receivers = np.ascontiguousarray(receivers[some])
        key = visit_keys(versions.source, versions.start)
        column = self.columns(versions.cell, add=True)
        theta, omega = entry_weights(versions.a, versions.b, versions.kappa, versions.n,
                                     self.model)  # fmt: skip
        self._make_room(len(vid))
        r, p = self._arrays()
        _receive(r, p, self._table, self._shift, self._state, versions, vid, theta, omega, key,
                 column, receivers, float(t), self.t_ref, self.half_life_s)  # fmt: skip

    def _make_room(self, count: int) -> None:
        """Room for `count` more rows: compact once tombstones are half the rows, double the
        arrays when full, and the hash table with them."""
        tombstones = int(self._state[1])
        if tombstones >= max(self._min_rows, self.size // 2):
            self._compact()
        capacity = len(self._rows["key"])
        if self.size + count > capacity:
            grown = _empty_rows(max(2 * capacity, self.size + count), self.width)
            for name, column in self._rows.items():
                grown[name][: self.size] = column[: self.size]
            self._rows = grown
            self._grow_table(len(grown["key"]))

    def _grow_table(self, rows: int) -> None:
        """A hash table at most half full for `rows` rows; the index rebuilt."""
        size = 1 << max(4, int(2 * rows - 1).bit_length())
        self._table = np.full(size, -1, dtype=np.int64)
        self._shift = np.uint64(64 - (size.bit_length() - 1))
        self._reindex()

    def _reindex(self) -> None:
        r, p = self._arrays()
        _rebuild_index(r, p, self._table, self._shift, self.size)

    def _compact(self) -> None:
        """Drop the tombstones; rebuild the index."""
        keep = self.live()
        for column in self._rows.values():
            column[: len(keep)] = column[keep]
            column[len(keep) : self.size] = 0
        self._state[:] = (len(keep), 0)
        self._reindex()

    # ------------------------------------------------------------------------ forgetting

    def _release(self, rows: np.ndarray, masks: np.ndarray) -> None:
        r, p = self._arrays()
        _release_rows(r, p, self._state, np.asarray(rows, dtype=np.int64),
                      np.ascontiguousarray(masks), self.t_ref, self.half_life_s)  # fmt: skip

    def forget(self, rows: np.ndarray, slots: np.ndarray) -> None:
        """Holder slots[i] drops row rows[i] from its map."""
        if not len(rows):
            return
        touched, at = np.unique(rows, return_inverse=True)
        masks = np.zeros((len(touched), self.width), dtype=np.uint64)
        bits.set_bits(masks, at, slots)
        self._release(touched, masks)

    def drop(self, rows: np.ndarray) -> None:
        """Every holder drops these rows (e.g. entries older than map.max_age_s)."""
        rows = np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows)
        if len(rows):
            self._release(rows, self.holders[rows])

    def free(self, slots: np.ndarray) -> None:
        """Holders that left: their maps are emptied and their slots can be reused."""
        slots = np.asarray(slots, dtype=np.int64)
        if not len(slots):
            return
        mask = bits.mask_of(slots, self.width)
        touched = bits.meeting(self.holders, mask)
        fresh = _empty_cells(len(slots), self._columns_room, self._depth)
        for name, values in self._cells.items():
            if name not in _PER_COLUMN:
                values[slots] = fresh[name]
        self._cells["changed"] &= ~mask
        self._cells["robust"][:, slots] = 0.0
        self._rows["holders"][touched] &= ~mask
        self._rows["forwarded"][touched] &= ~mask
        dead = ~self._rows["holders"][touched].any(axis=1)
        became = dead & ~self._rows["dead"][touched]
        self._state[1] += int(np.count_nonzero(became))
        self._rows["dead"][touched] = dead
        self._rows["waiting"][touched[dead]] = False

    def prune(self, max_entries: int, keep: int, early: int | None = None) -> None:
        """Once a holder has more than `max_entries` entries, it drops its oldest (by last
        sample) down to `keep`, and so does every holder above `early` at the same time (one
        pass for many: holders then cross the limit seldom)."""
        held = self.held
        if not (held > max_entries).any():
            return
        over = np.flatnonzero(held > (max_entries if early is None else early))
        live = self.live()
        by_age = live[np.argsort(self.entries.last[live])]
        holds = bits.column(self.holders[by_age], over)
        dropped = holds & (np.cumsum(holds, axis=0, dtype=np.int32) <= held[over] - keep)
        at, which = np.nonzero(dropped)
        self.forget(by_age[at], over[which])

    def expire(self, t: float, max_age_s: float) -> None:
        """Drop every entry whose last sample is more than max_age_s before t."""
        self.drop((t - self.entries.last > max_age_s) & ~self.column_of("dead"))

    # ------------------------------------------------------------------------ reading

    def fused(self) -> tuple[np.ndarray, np.ndarray]:
        """What the holders fuse per (holder slot, cell column): ((slots, columns, STATS)
        decay-weighted sums, (slots, columns) entries that weigh) — the plain sums, or with
        trimming the robust ones (computed again where they changed)."""
        if not self.trim:
            return self.sums, self._cells["weighing"]
        changed = np.flatnonzero(self._cells["column_changed"])
        if len(changed):
            r, p = self._arrays()
            _settle(r, p, changed, self.t_ref, self.half_life_s, self.trim)
        robust = self._cells["robust"].transpose(1, 0, 2)  # (slots, columns, ROBUST_SUMS)
        return robust[..., :STATS], robust[..., STATS]

    def cell_sums(self, slots: np.ndarray, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((k, STATS) fused sums, (k,) entries that weigh) of holder slots[i] in cell column
        columns[i] (zeros for -1), as `fused` gives them; with trimming only these pairs'
        robust sums are computed again (a pair nobody reads waits)."""
        if not len(self.cells):
            return np.zeros((len(columns), STATS)), np.zeros(len(columns), dtype=np.int64)
        sums_table, weighing_table, row = self.fused_rows(slots, columns)
        known = row >= 0
        at = np.where(known, row, 0)
        # gathered through one flat index with np.take, ≈ 4× faster than a pair of index arrays
        sums = np.take(sums_table, at, axis=0)[:, :STATS]
        weighing = np.take(weighing_table, at).astype(np.int64)
        sums[~known], weighing[~known] = 0.0, 0
        return sums, weighing

    def fused_rows(
        self, slots: np.ndarray, columns: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where `cell_sums` reads, without gathering: a table of fused sums (rows, ≥ STATS),
        a table of entries that weigh (rows,), and the row of each pair (slots[i], columns[i])
        in both (-1 where columns[i] is -1)."""
        slots, columns = np.asarray(slots, dtype=np.int64), np.asarray(columns, dtype=np.int64)
        known = columns >= 0
        column = np.where(known, columns, 0)
        if not self.trim:
            sums_table = self.sums.reshape(-1, STATS)
            weighing_table = self._cells["weighing"].reshape(-1)
            row = slots * self._columns_room + column
        else:
            r, p = self._arrays()
            _settle_pairs(r, p, slots, columns, self.t_ref, self.half_life_s, self.trim)
            robust = self._cells["robust"]
            sums_table = robust.reshape(-1, ROBUST_SUMS)
            weighing_table = sums_table[:, STATS]
            row = column * robust.shape[1] + slots
        return sums_table, weighing_table, np.where(known, row, -1)

    def claim_evidence(
        self, slots: np.ndarray, columns: np.ndarray, sources: np.ndarray, t: float
    ) -> tuple[np.ndarray, ...]:
        """What holder slots[i] (source id sources[i]) holds in cell column columns[i] to test
        a claim of a change by someone else: the newest such claim's θ and ω (nan, 0: none),
        and the θ and information W (decayed to t) of its entries from visits begun before
        that claim (nan, 0: none)."""
        r, p = self._arrays()
        row, before = _claim_evidence(
            r, p, np.asarray(slots, dtype=np.int64), np.asarray(columns, dtype=np.int64),
            np.asarray(sources, dtype=np.int64), self.t_ref, self.half_life_s,
        )  # fmt: skip
        held = row >= 0
        theta, omega = np.full(len(row), np.nan), np.zeros(len(row))
        theta[held], omega[held] = (
            self.column_of("theta")[row[held]],
            self.column_of("omega")[row[held]],
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            theta_before = before[:, 1] / before[:, 0]
        return theta, omega, theta_before, self.decay_factor(t) * before[:, 0]

    def since_of(self, slots: np.ndarray, columns: np.ndarray) -> np.ndarray:
        """The since [s] of holder slots[i] in cell column columns[i]."""
        return self._cells["since"][slots, columns]

    def held_by(self, slot: int) -> Entries:
        """The map of one holder."""
        return take(self.entries, bits.column(self.holders, np.array([slot]))[:, 0])

    def union(self) -> tuple[Entries, np.ndarray]:
        """The merge of every holder's map (per key its newest version held by anyone), and
        the rows of those versions."""
        held = self.live()
        e, key = self.entries, self.column_of("key")
        order = held[np.lexsort((self.vid[held], e.claim[held], e.kappa[held], e.b[held],
                                 e.a[held], e.n[held]))]  # fmt: skip
        order = order[np.argsort(key[order], kind="stable")]
        newest = np.append(key[order][1:] != key[order][:-1], True)
        rows = order[newest] if len(order) else order
        return take(e, rows), rows

    def offered(self, t: float, window_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Rows gained within window_s before t that someone has not forwarded, and for each
        the set of those holders ((rows, width) bitsets); rows gained earlier are no longer
        offered (their holders count them as forwarded)."""
        r = self._rows
        rows = np.flatnonzero(r["waiting"][: self.size])
        stale = rows[r["gained_at"][rows] < t - window_s - 1e-9]
        r["forwarded"][stale] |= r["holders"][stale]
        r["waiting"][stale] = False
        rows = rows[r["gained_at"][rows] >= t - window_s - 1e-9]
        r["waiting"][rows] = False
        rows, offers = bits.missing(r["holders"], r["forwarded"], rows)
        r["waiting"][rows] = True
        return rows, offers

    def mark_forwarded(self, rows: np.ndarray, slots: np.ndarray) -> None:
        bits.set_bits(self._rows["forwarded"], rows, slots)

    def rearm(self, rows: np.ndarray, slots: np.ndarray, t: float) -> None:
        """The holders `slots` will forward the versions `rows` again (store-carry-forward)."""
        if len(rows) and len(slots):
            r = self._rows
            bits.remove(
                r["forwarded"], np.asarray(rows, dtype=np.int64), bits.mask_of(slots, self.width)
            )
            r["waiting"][rows] = True
            r["gained_at"][rows] = t
