"""DSRC radio of the beacon rounds (model.md §6): per-link delivery, latency, message age.

Every round each vehicle broadcasts one beacon: its stable integer uid, the time stamp of the
round and a payload (the values the cooperation scheme exchanges, e.g. θ̂ or the information
pair (1/P, θ̂/P)). Each directed link src → dst in range is delivered independently, with
probability 1 (`ideal`) or the Nakagami-m reception probability of its distance, and then
takes a latency drawn uniformly in `network.latency_ms`.

Timing. A round at time t is combined at the end of its period T = 1/beacon_hz, so a message
sent at t_s with latency L arrives in the first round t with t_s + L ≤ t + T: a latency up to
one period arrives in its own round, a longer one in a later round, carrying the value of its
send time (stale). A message older than `network.max_age_s` (t − t_s > max_age) is discarded.

Store. Messages in flight are kept in a small struct of arrays keyed by
key = (dst uid << 32) | src uid and sorted by (key, stamp), so rows may move between rounds
(vehicles leave) without losing them. When a message arrives, every older message of the same
link still in flight is dropped: a receiver always uses the newest fresh value of each
neighbour, and values never go back in time. What arrives in a round is the `Reception`:
one entry per directed link that delivered in the round (newest value), sorted by (dst, src)
in the caller's rows. Messages from or to vehicles that are no longer present are dropped.

The degree a beacon could carry (model.md §6) is not modelled as a field: the consensus computes the
weights from the graph of links delivered both ways in the round, which is what both ends of
a link can know after the round's two-way exchange.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
import scipy.sparse as sp

from coopest.network.graph import directed_links, fixed_topology, range_graph
from coopest.physics.numeric import c_exp

if TYPE_CHECKING:
    from coopest.config import NetworkConfig

_UID_BITS = 32
_UID_MASK = (1 << _UID_BITS) - 1
_TIME_EPS = 1e-9  # [s] tolerance of the round-time comparisons


def delivery_probability(distance: np.ndarray, radius: float, m: int) -> np.ndarray:
    """Nakagami-m reception probability P(d) = e^(−m·u) · Σ_{k<m} (m·u)^k / k!, u = (d/R)²
    (model.md §6; path-loss exponent 2, R = distance of mean power at the
    threshold). For m = 3: P = e^(−3u)(1 + 3u + 4.5u²)."""
    mu = m * (np.asarray(distance, dtype=float) / radius) ** 2
    term = np.ones_like(mu)
    total = np.ones_like(mu)
    for k in range(1, m):
        term = term * mu / k
        total = total + term
    return c_exp(-mu) * total


class RadioConstants(NamedTuple):
    """The channel of model.md §6 in the form :class:`Radio` takes."""

    topology: str  # "range", or a fixed topology (coopest.network.graph.fixed_topology)
    range_m: float  # R [m]
    degree: int  # ring lattice degree
    edges: tuple[tuple[int, int], ...]  # explicit edge list (topology "edges")
    ideal: bool  # deliver every link (else Nakagami-m)
    nakagami_m: int  # shape m of the delivery probability
    latency_s: tuple[float, float]  # uniform latency [low, high] [s]
    max_age_s: float  # older messages are discarded [s]
    period_s: float  # T = 1/beacon rate [s]

    @classmethod
    def of(cls, network: NetworkConfig) -> RadioConstants:
        low, high = network.latency_ms
        if not 0.0 <= low <= high:
            raise ValueError(f"latency [{low}, {high}] ms: expected 0 ≤ low ≤ high")
        return cls(
            topology=network.topology,
            range_m=float(network.range_m),
            degree=int(network.degree),
            edges=tuple(network.edges),
            ideal=network.radio == "ideal",
            nakagami_m=int(network.nakagami_m),
            latency_s=(low / 1000.0, high / 1000.0),
            max_age_s=float(network.max_age_s),
            period_s=1.0 / network.beacon_hz,
        )


@dataclass(frozen=True)
class Reception:
    """The messages that arrived in a round: per directed link src → dst (rows of the round's
    vehicles), the newest fresh message, sorted by (dst, src).

    `stamp` [s] is the send time of the value held; `values[name]` the payload field as sent.
    """

    src: np.ndarray
    dst: np.ndarray
    stamp: np.ndarray
    values: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.src)


@dataclass(frozen=True)
class Links:
    """Outcome of one beacon round over n vehicles.

    `src`, `dst`, `distance` [m], `delivered` describe this round's beacons on every directed
    link in range (one entry per link, delivered or not: the edges table); `received` is what
    arrived in the round (possibly sent in earlier rounds). `late` counts this round's
    delivered beacons that arrive in a later round, `expired` the messages discarded in this
    round for being older than max_age.
    """

    t: float
    n: int
    src: np.ndarray
    dst: np.ndarray
    distance: np.ndarray
    delivered: np.ndarray
    received: Reception
    late: int
    expired: int

    @property
    def stats(self) -> dict[str, int]:
        """Radio statistics of the round (network table)."""
        delivered = int(np.count_nonzero(self.delivered))
        return {
            "vehicles": self.n,
            "links_in_range": len(self.src),
            "delivered": delivered,
            "dropped": len(self.src) - delivered,
            "late": self.late,
            "expired": self.expired,
            "received": len(self.received),
        }


@dataclass
class _Messages:
    """Messages as a struct of arrays, sorted by (key, stamp)."""

    key: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    stamp: np.ndarray = field(default_factory=lambda: np.empty(0))
    arrival: np.ndarray = field(default_factory=lambda: np.empty(0))
    values: dict[str, np.ndarray] = field(default_factory=dict)

    def take(self, index: np.ndarray) -> _Messages:
        return _Messages(
            self.key[index],
            self.stamp[index],
            self.arrival[index],
            {k: v[index] for k, v in self.values.items()},
        )

    @staticmethod
    def merge(old: _Messages, new: _Messages) -> _Messages:
        """Both sorted by (key, stamp) and every new stamp ≥ every old one: a stable sort on
        the key keeps (key, stamp) order, and on two sorted runs it is a linear merge."""
        if not len(old.key):
            return new
        if set(old.values) != set(new.values):
            raise ValueError("the payload fields must stay the same from round to round")
        key = np.concatenate([old.key, new.key])
        order = np.argsort(key, kind="stable")
        return _Messages(
            key[order],
            np.concatenate([old.stamp, new.stamp])[order],
            np.concatenate([old.arrival, new.arrival])[order],
            {k: np.concatenate([v, new.values[k]])[order] for k, v in old.values.items()},
        )


class Radio:
    """The radio channel and the vehicles' message stores, round after round.

    Each round's candidate links are the range graph (topology "range"), the fixed
    topology over the vehicles in uid order, or an adjacency the caller gives over its rows.
    Every link of a fixed graph is a candidate whatever its length: the `ideal` radio delivers
    them all, `nakagami` draws with the link's actual distance.
    """

    def __init__(self, constants: RadioConstants):
        self.constants = constants
        self.period = constants.period_s
        self._in_flight = _Messages()
        self._fixed: tuple[int, sp.csr_matrix] | None = None

    @classmethod
    def of(cls, network: NetworkConfig) -> Radio:
        """The radio of an experiment's `[network]` section."""
        return cls(RadioConstants.of(network))

    def exchange(
        self,
        t: float,
        uids: np.ndarray,
        positions: np.ndarray,
        rng: np.random.Generator,
        adjacency: sp.spmatrix | None = None,
        payload: dict[str, np.ndarray] | None = None,
    ) -> Links:
        """Broadcast every vehicle's beacon at time t [s] and deliver what arrives in the round.

        `uids` (n,) are the vehicles' stable integer ids (0 ≤ uid < 2³², never reused; a
        table of max(uid) entries is built per round, so give them densely, e.g. a counter),
        `positions` (n, 2) [m], `payload` maps field names to (n,) arrays sent by each vehicle
        (the same fields every round). `adjacency` (n × n over the rows) overrides the
        candidate links of `network.topology`. The random draws (delivery, then latency) are
        made in (dst uid, src uid) order, so the outcome does not depend on the row order.
        """
        net = self.constants
        uids = np.asarray(uids, dtype=np.int64)
        n = len(uids)
        payload = {} if payload is None else payload
        order = np.argsort(uids, kind="stable")
        by_uid = uids[order]
        if n and (by_uid[0] < 0 or by_uid[-1] > _UID_MASK or np.any(np.diff(by_uid) == 0)):
            raise ValueError("uids must be distinct integers in [0, 2³²)")
        pos = np.asarray(positions, dtype=float)[order]
        graph = self._candidates(n, pos, order, adjacency)
        cand = directed_links(graph, pos)

        if net.ideal:
            delivered = np.ones(len(cand), dtype=bool)
        else:
            p = delivery_probability(cand.distance, net.range_m, net.nakagami_m)
            delivered = rng.random(len(cand)) < p
        low, high = net.latency_s
        sent = np.flatnonzero(delivered)
        latency = rng.uniform(low, high, len(sent)) if high > low else np.full(len(sent), low)
        src_row = order[cand.src[sent]]
        new = _Messages(
            key=(by_uid[cand.dst[sent]] << _UID_BITS) | by_uid[cand.src[sent]],
            stamp=np.full(len(sent), float(t)),
            arrival=t + latency,
            values={k: np.asarray(v)[src_row] for k, v in payload.items()},
        )
        late = int(np.count_nonzero(new.arrival > t + self.period + _TIME_EPS))

        pool = _Messages.merge(self._in_flight, new)
        fresh = t - pool.stamp <= net.max_age_s + _TIME_EPS
        arrived = pool.arrival <= t + self.period + _TIME_EPS
        got = np.flatnonzero(fresh & arrived)
        key = pool.key[got]
        newest = np.ones(len(key), dtype=bool)  # the last message of each key
        newest[:-1] = key[1:] != key[:-1]
        got = got[newest]
        waiting = np.flatnonzero(fresh & ~arrived)
        self._in_flight = pool.take(waiting[~_overtaken(pool, waiting, got)])

        return Links(
            t=float(t),
            n=n,
            src=order[cand.src],
            dst=order[cand.dst],
            distance=cand.distance,
            delivered=delivered,
            received=_reception(pool, got, by_uid, order),
            late=late,
            expired=int(np.count_nonzero(~fresh)),
        )

    def _candidates(
        self, n: int, pos: np.ndarray, order: np.ndarray, adjacency: sp.spmatrix | None
    ) -> sp.csr_matrix:
        """Candidate graph over the vehicles in uid order."""
        if adjacency is not None:
            graph = sp.csr_matrix(adjacency)[order][:, order]
            graph.sum_duplicates()
            graph.eliminate_zeros()
            graph.sort_indices()
            return graph
        net = self.constants
        if net.topology == "range":
            return range_graph(pos, net.range_m)
        if self._fixed is None or self._fixed[0] != n:
            self._fixed = (n, fixed_topology(net.topology, n, net.degree, net.edges))
        return self._fixed[1]


def _overtaken(pool: _Messages, waiting: np.ndarray, got: np.ndarray) -> np.ndarray:
    """Which messages still in flight (`waiting`, indices into the pool) are older than a
    message of the same link that arrived (`got`): they would carry an older value than the
    one already used."""
    if not len(waiting) or not len(got):
        return np.zeros(len(waiting), dtype=bool)
    got_key, wait_key = pool.key[got], pool.key[waiting]
    at = np.minimum(np.searchsorted(got_key, wait_key), len(got) - 1)
    return (got_key[at] == wait_key) & (pool.stamp[waiting] < pool.stamp[got[at]])


def _reception(
    pool: _Messages, got: np.ndarray, by_uid: np.ndarray, order: np.ndarray
) -> Reception:
    """The arrived messages `got` (indices into the pool) between vehicles still present, with
    their keys mapped to the caller's rows, sorted by (dst, src) row."""
    n = len(by_uid)
    key = pool.key[got]
    if n == 0:
        got = got[:0]
        dst = src = np.empty(0, dtype=np.int64)
    else:
        row_of_uid = np.full(by_uid[-1] + 2, -1, dtype=np.int64)  # last slot: uid not present
        row_of_uid[by_uid] = order
        dst, src = _rows_of_keys(key, row_of_uid)
        present = (dst >= 0) & (src >= 0)
        if not present.all():
            got, dst, src = got[present], dst[present], src[present]
        if np.any(np.diff(order) < 0):  # rows not in uid order: sort by (dst, src) row
            resort = np.argsort(dst * n + src, kind="stable")
            got, dst, src = got[resort], dst[resort], src[resort]
    return Reception(
        src=src,
        dst=dst,
        stamp=pool.stamp[got],
        values={k: v[got] for k, v in pool.values.items()},
    )


@numba.njit(cache=True)
def _rows_of_keys(key, row_of_uid):
    """The (dst, src) rows of each message key (dst uid << _UID_BITS | src uid) by the table of
    rows by uid, −1 for a vehicle not present (a uid beyond the table reads its last slot)."""
    beyond = len(row_of_uid) - 1
    dst = np.empty(len(key), dtype=np.int64)
    src = np.empty(len(key), dtype=np.int64)
    for i in range(len(key)):
        dst[i] = row_of_uid[min(key[i] >> _UID_BITS, beyond)]
        src[i] = row_of_uid[min(key[i] & _UID_MASK, beyond)]
    return dst, src
