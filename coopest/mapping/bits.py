"""Sets of holders as bitsets: row r of a (rows, words) uint64 array holds slot s in bit
s mod 64 of word s // 64. One OR combines 64 holders at once, which is what makes gossip over a
thousand vehicles affordable (a beacon's entries reach all of its receivers in a few words).

The numpy functions work on many sets at once; `lowest` and `position` are for the compiled
kernels (`first_members` here, coopest.mapping.store), which walk the members of a set;
`set_bits`, `missing`, `remove`, `unions` and `meeting` are compiled because the map applies
them to every link, waiting row, version delivered or row held each step, where numpy's
gathered copies cost more than the work (a plain numpy expression in each docstring, which
the tests compare them with)."""

from __future__ import annotations

import numba
import numpy as np

WORD = 64
_ONE = np.uint64(1)
_POSITIONS = np.arange(WORD, dtype=np.uint64)
# position of a word's only set bit by de Bruijn multiplication: (bit · D) >> 58 is distinct
# for each of the 64 bits
_DE_BRUIJN = np.uint64(0x03F79D71B4CB0A89)
_SHIFT = np.uint64(58)
_POSITION_OF = np.zeros(WORD, dtype=np.int64)
_POSITION_OF[((_ONE << _POSITIONS) * _DE_BRUIJN) >> _SHIFT] = np.arange(WORD)


def words_for(slots: int) -> int:
    """Words per bitset for `slots` holders (at least one)."""
    return max(1, -(-slots // WORD))


def bit(slots: np.ndarray) -> np.ndarray:
    """The word value of each slot's bit."""
    return np.left_shift(_ONE, (np.asarray(slots, dtype=np.int64) % WORD).astype(np.uint64))


def set_bits(words: np.ndarray, rows: np.ndarray, slots: np.ndarray) -> None:
    """Add slot `slots[i]` to the set in row `rows[i]`, in place (repeats allowed):
    ``np.bitwise_or.at(words, (rows, slots // WORD), bit(slots))``."""
    _set_bits(words, np.asarray(rows, dtype=np.int64), np.asarray(slots, dtype=np.int64))


def sets(rows: np.ndarray, slots: np.ndarray, count: int, width: int) -> np.ndarray:
    """(count, width) bitsets: row rows[i] holds slot slots[i] (repeats allowed)."""
    out = np.zeros((count, width), dtype=np.uint64)
    set_bits(out, rows, slots)
    return out


@numba.njit(cache=True)
def _set_bits(words, rows, slots) -> None:
    for i in range(len(rows)):
        words[rows[i], slots[i] // WORD] |= _ONE << np.uint64(slots[i] % WORD)


def mask_of(slots: np.ndarray, width: int) -> np.ndarray:
    """One bitset (width,) holding `slots`."""
    out = np.zeros((1, width), dtype=np.uint64)
    set_bits(out, np.zeros(len(slots), dtype=np.int64), slots)
    return out[0]


def has(words: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """Whether row i holds slot slots[i] ((rows, width) words, (rows,) slots)."""
    slots = np.asarray(slots, dtype=np.int64)
    word = words[np.arange(len(slots)), slots // WORD]
    return (word & bit(slots)) != 0


def column(words: np.ndarray, slot: np.ndarray) -> np.ndarray:
    """(rows, k) bool: whether each row holds each of the slots `slot` (k,)."""
    slot = np.asarray(slot, dtype=np.int64)
    return (words[:, slot // WORD] & bit(slot)) != 0


def pairs(words: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, slots) of every set bit, by row then slot."""
    row, word = np.nonzero(words)
    values = words[row, word]
    hit = ((values[:, None] >> _POSITIONS) & _ONE).astype(bool)
    at, position = np.nonzero(hit)
    return row[at], word[at] * WORD + position


def count(words: np.ndarray) -> np.ndarray:
    """Holders in each row."""
    return np.bitwise_count(words).sum(axis=1, dtype=np.int64)


@numba.njit(cache=True, inline="always")
def lowest(word: np.uint64) -> np.uint64:
    """The lowest set bit of a (nonzero) word, as a word: walk a set by `word ^= lowest(word)`."""
    return word & (~word + _ONE)


@numba.njit(cache=True, inline="always")
def position(low: np.uint64) -> int:
    """The position 0 … 63 of a word's only set bit."""
    return _POSITION_OF[(low * _DE_BRUIJN) >> _SHIFT]


@numba.njit(cache=True)
def missing(
    words: np.ndarray, minus: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Of `rows`, those whose set words[row] without the members of minus[row] is not empty,
    and those sets ((kept, width)): ``s = words[rows] & ~minus[rows]``, kept where
    ``s.any(axis=1)``, in one pass without the gathered copies."""
    width = words.shape[1]
    kept, out = np.empty(len(rows), dtype=np.int64), np.empty((len(rows), width), dtype=np.uint64)
    n = 0
    for row in rows:
        members = np.uint64(0)
        for w in range(width):
            out[n, w] = words[row, w] & ~minus[row, w]
            members |= out[n, w]
        if members != 0:
            kept[n] = row
            n += 1
    return kept[:n], out[:n]


@numba.njit(cache=True)
def meeting(words: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The rows whose set shares a member with `mask` ((width,)), ascending:
    ``np.flatnonzero((words & mask).any(axis=1))``, without the (rows, width) temporary."""
    found = np.empty(words.shape[0], dtype=np.int64)
    n = 0
    for row in range(words.shape[0]):
        for w in range(words.shape[1]):
            if words[row, w] & mask[w]:
                found[n] = row
                n += 1
                break
    return found[:n]


@numba.njit(cache=True)
def unions(words: np.ndarray, rows: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(len(starts), width) bitsets: set g is the union of the sets words[rows[k]] for k in
    starts[g] … starts[g + 1] − 1 (the last group to the end of `rows`; `starts` increasing,
    from 0): ``np.bitwise_or.reduceat(words[rows], starts)``."""
    width = words.shape[1]
    out = np.zeros((len(starts), width), dtype=np.uint64)
    for g in range(len(starts)):
        end = starts[g + 1] if g + 1 < len(starts) else len(rows)
        for k in range(starts[g], end):
            for w in range(width):
                out[g, w] |= words[rows[k], w]
    return out


@numba.njit(cache=True)
def remove(words: np.ndarray, rows: np.ndarray, mask: np.ndarray) -> None:
    """Take the members of `mask` ((width,)) out of the sets in rows `rows`, in place
    (``words[rows] &= ~mask``; repeats allowed)."""
    for row in rows:
        for w in range(words.shape[1]):
            words[row, w] &= ~mask[w]


@numba.njit(cache=True)
def first_members(words: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of the sets in the rows of `words` ((rows, width), in priority order), each slot's first
    limit[slot] memberships: (row, slot) pairs by row, then slot. `limit` ((width · 64,) int64)
    is reduced by what is taken; the walk stops once every slot has its share."""
    width = words.shape[1]
    room = np.zeros(width, dtype=np.uint64)  # the slots that still take
    remaining, total = 0, 0
    for slot in range(len(limit)):
        if limit[slot] > 0:
            room[slot // WORD] |= _ONE << np.uint64(slot % WORD)
            remaining += 1
            total += limit[slot]
    rows, slots = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64)
    taken = 0
    for row in range(len(words)):
        if remaining == 0:
            break
        for w in range(width):
            members = words[row, w] & room[w]
            while members != 0:
                low = lowest(members)
                members ^= low
                slot = w * WORD + position(low)
                rows[taken], slots[taken] = row, slot
                taken += 1
                limit[slot] -= 1
                if limit[slot] == 0:
                    room[w] ^= low
                    remaining -= 1
    return rows[:taken], slots[:taken]
