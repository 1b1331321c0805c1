"""The friction map as a cooperation scheme, `consensus.scheme = "map"` (model.md §12).

Road friction belongs to places: every connected vehicle keeps a map of cells (edge, lane,
50 m bin) filled with *entries*, the least-squares statistics of its own regression during one
visit of one cell (coopest.mapping.entries), and the vehicles gossip entries, not estimates.

Per SUMO step the loop calls `adapt(t, rows, own, places)` with the step's data of the
on-board estimator (:class:`~coopest.consensus.inputs.OwnData`) and where each vehicle is
(:class:`~coopest.consensus.inputs.Places`): a vehicle adds its step to its *open visit* of
its cell; when it leaves the cell the visit becomes a finished entry of its own map (if it
gathered at least `min_information`, or was sent already). A change alarm of the vehicle's own
estimator restarts the visit's data (model.md §12, changes of the road). Per beacon round, as
for every scheme,

    payload = scheme.beacon(t, rows); scheme.forge(payload, liars, theta)
    links = radio.exchange(..., payload=payload); scheme.round(t, rows, links, places)

**The beacon.** Each vehicle sends at most `entries_per_beacon` entries, fresh and hazard
first: its open visit when it has new samples and enough information (at most once per
`carry_period_s`, and always once its visit is finished), then the entries of its map that it
received within `forward_window_s` and has not forwarded yet — its own first, then by
increasing μ̂ (ice first). An entry with μ̂ ≤ `hazard_mu` is carried: every `carry_period_s`
its holder offers it again, so vehicles carry warnings along the road and across to the other
carriageway (store-carry-forward), while a dry entry travels only as far as fresh forwarding
takes it.
A beacon's size is a fixed header plus a fixed size per entry (`inputs.HEADER_BYTES`,
`inputs.ENTRY_BYTES`; `beacon_bytes` after each `beacon`).

**Over the radio.** The radio carries one (n,) payload field, `map_beacon`: each sender's
beacon id. The entries themselves stay in the scheme's outbox, a table of this and the recent
rounds' beacon contents by value, kept as long as the radio may deliver them
(`message_max_age_s`); a message that arrives late, or a repeat, carries the contents of its
send time. `round` turns what arrived into, per distinct version sent, the set of vehicles
that received it, and merges those into the maps (coopest.mapping.store). A vehicle ignores
entries about its own visits: it has its own data.

**Lying vehicles** (`forge`): a liar's own entries leave with θ = its lying value and the
largest information any entry of the fleet's maps has (the most an honest entry could
plausibly carry), at most what its samples can carry, its residual kept; it always claims its
current cell.

**What a vehicle knows** (`knowledge`, `estimate`): mu_coop is the fused μ̂ of its current
cell (its map and its open visit there) when the cell is known, else its local estimate;
mu_ahead the lowest fused μ̂ of a known cell on its route that starts within (0, preview_m]
ahead, on any lane of the route's edges (lanes are changed more often than routes: a hazard
on any lane ahead is reported), ahead_m the distance to that cell's start.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
import scipy.sparse as sp

from coopest.consensus.inputs import OwnData, Places, RoadGeometry
from coopest.mapping import bits
from coopest.mapping.cells import NO_CELL, cell_ids, ranges, route_cells
from coopest.mapping.cloud import Cloud, due, phase
from coopest.mapping.entries import (
    MAX_INFORMATION_PER_SAMPLE,
    Entries,
    concat,
    entries,
    no_entries,
    take,
)
from coopest.mapping.inputs import ENTRY_BYTES, HEADER_BYTES, Knowledge, MapConstants
from coopest.mapping.store import Store
from coopest.mapping.table import map_rows
from coopest.network.graph import link_components

if TYPE_CHECKING:
    from coopest.config import Experiment
    from coopest.consensus.schemes import Payload, RoundResult
    from coopest.network.radio import Links

PAYLOAD = "map_beacon"
_GOLDEN = 0.6180339887498949  # phases of the carry period
_SILVER = 0.4142135623730951  # of the cloud uploads
_BRONZE = 0.3027756377319946  # of the cloud downloads
_PRUNED = 0.8  # a vehicle over max_entries forgets its oldest down to this share of it
_EARLY = 0.95  # … and so do, in the same pass, those above this share


class CellViews(NamedTuple):
    """Per vehicle, of its current cell (MapScheme._cell_views)."""

    theta_map: np.ndarray  # the map's θ̂ and sd without the open visit (M)
    sd_map: np.ndarray
    theta: np.ndarray  # fused with it (M ⊕ O)
    sd: np.ndarray
    known: np.ndarray  # bool: the cell is known
    visiting: np.ndarray  # bool: the open visit has samples that weigh
    theta_own: np.ndarray  # the open visit's θ and variance (inf where it does not weigh)
    var_own: np.ndarray
    disagrees: np.ndarray  # bool: the open visit disagrees with M


class MapRows(NamedTuple):
    """Per-vehicle state of the map scheme (its maps are in the scheme's store, by slot)."""

    holder: np.ndarray  # int: stable id of the vehicle as a source of entries
    slot: np.ndarray  # int: its holder slot in the store (-1 until its first step)
    cell: np.ndarray  # int: the cell of its open visit (NO_CELL: none)
    start: np.ndarray  # [s] when the open visit began
    a: np.ndarray  # the open visit's A, b (model.md §11 sums), samples
    b: np.ndarray
    n: np.ndarray
    kappa: np.ndarray  # the residual scale κ at its last block
    claim: np.ndarray  # bool: its data disagreed with the map during the visit (a change)
    first: np.ndarray  # [s] its first and last sample (NaN: none yet)
    last: np.ndarray
    sent_n: np.ndarray  # int: samples of the open visit in its last beacon
    sent_t: np.ndarray  # [s] when it was last in a beacon (NaN: not yet)
    theta_local: np.ndarray  # the on-board estimate, from the last step
    theta_local_sd: np.ndarray
    theta: np.ndarray  # what it knows (Knowledge), after the last step
    theta_sd: np.ndarray
    known: np.ndarray
    mu_ahead: np.ndarray
    ahead_m: np.ndarray
    next_upload: np.ndarray  # [s] its next cloud upload and download (NaN: not scheduled)
    next_download: np.ndarray


def _distinct(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(ids, return_inverse=True) for ids within a short range (a few rounds of
    beacon ids): by a presence table instead of a sort."""
    if not len(ids):
        return ids, ids
    low = ids.min()
    present = np.zeros(ids.max() - low + 1, dtype=bool)
    present[ids - low] = True
    return np.flatnonzero(present) + low, (np.cumsum(present) - 1)[ids - low]


class _Outbox:
    """The contents of the beacons that may still arrive, by value: one table per round,
    each sorted by beacon id (a round's ids are above every earlier round's)."""

    def __init__(self) -> None:
        self.rounds: list[tuple[float, np.ndarray, np.ndarray, Entries]] = []

    def add(self, t: float, beacon: np.ndarray, vid: np.ndarray, e: Entries) -> None:
        self.rounds.append((float(t), beacon, vid, e))

    def drop_before(self, t: float) -> None:
        self.rounds = [r for r in self.rounds if r[0] >= t]

    def of_beacons(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For every slot of the beacons `ids` (ascending): its version id, where it is (an
        index into `entries_at`), and which of the ids it belongs to."""
        vids, where, which, offset = [], [], [], 0
        for _, beacon, vid, _ in self.rounds:
            slot, of = ranges(
                np.searchsorted(beacon, ids, "left"), np.searchsorted(beacon, ids, "right")
            )
            vids.append(vid[slot])
            where.append(offset + slot)
            which.append(of)
            offset += len(vid)
        empty = [np.empty(0, dtype=np.int64)]
        return tuple(np.concatenate(empty + part) for part in (vids, where, which))

    def entries_at(self, where: np.ndarray) -> Entries:
        """The entries at slot locations from `of_beacons`, in their order."""
        parts, at, offset = [no_entries()], [np.empty(0, dtype=np.int64)], 0
        for *_, vid, e in self.rounds:
            mine = np.flatnonzero((where >= offset) & (where < offset + len(vid)))
            parts.append(take(e, where[mine] - offset))
            at.append(mine)
            offset += len(vid)
        gathered = np.concatenate(at)  # a permutation of the positions in `where`
        back = np.empty_like(gathered)
        back[gathered] = np.arange(len(gathered))
        return take(concat(parts), back)


class MapScheme:
    """The friction map (module docstring)."""

    looks_ahead = True

    def __init__(self, k: MapConstants):
        self.k = k.checked()
        self.store = Store(k.model)
        self.cloud = Cloud(k) if k.cloud else None
        self.beacon_bytes = np.empty(0)
        self._outbox = _Outbox()
        self._slot_holder = np.full(self.store.capacity, -1, dtype=np.int64)
        self._slot_of_holder = np.empty(0, dtype=np.int64)  # by holder id (-1: not present)
        self._present = 0  # vehicles at the last _sync
        self._next_holder = 0
        self._next_vid = 0
        self._next_beacon = 0
        self._round_ids = np.empty(0, dtype=np.int64)  # this round's beacon ids, by row
        self._round_rows: MapRows | None = None
        self._last_beacon_t: float | None = None
        self._liars = np.empty(0, dtype=np.int64)  # holder ids known to lie, ascending
        self._lies = np.empty(0)  # and the θ they claim
        self._t = 0.0
        self._cell = np.empty(0, dtype=np.int64)
        self._places: Places | None = None
        self._stale = True

    @classmethod
    def of(cls, exp: Experiment) -> MapScheme:
        return cls(MapConstants.of(exp))

    # ------------------------------------------------------------------------ rows

    def new_rows(self, n: int) -> MapRows:
        holder = self._next_holder + np.arange(n, dtype=np.int64)
        self._next_holder += n
        nan, zero = np.full(n, np.nan), np.zeros(n)
        return MapRows(
            holder=holder,
            slot=np.full(n, -1, dtype=np.int64),
            cell=np.full(n, NO_CELL, dtype=np.int64),
            start=nan.copy(),
            a=zero.copy(),
            b=zero.copy(),
            n=np.zeros(n, dtype=np.int64),
            kappa=np.ones(n),
            claim=np.zeros(n, dtype=bool),
            first=nan.copy(),
            last=nan.copy(),
            sent_n=np.zeros(n, dtype=np.int64),
            sent_t=nan.copy(),
            theta_local=np.full(n, self.k.theta0),
            theta_local_sd=nan.copy(),
            theta=np.full(n, self.k.theta0),
            theta_sd=nan.copy(),
            known=np.zeros(n, dtype=bool),
            mu_ahead=nan.copy(),
            ahead_m=nan.copy(),
            next_upload=nan.copy(),
            next_download=nan.copy(),
        )

    def adapted_bank(self, rows: MapRows) -> None:
        return None

    # ------------------------------------------------------------------------ every step

    def adapt(self, t: float, rows: MapRows, own: OwnData, places: Places) -> None:
        """The step that ended at t [s]: each vehicle's own data joins its open visit; visits
        of cells left become entries; entries age out; the cloud exchanges (model.md §12)."""
        k = self.k
        self._t = float(t)
        self._sync(rows)
        dtypes = {"n": np.int64, "alarm": bool}
        own = OwnData(*(np.asarray(x, dtype=dtypes.get(name, float))
                        for name, x in zip(OwnData._fields, own, strict=True)))  # fmt: skip
        cell = cell_ids(places.edge, places.lane, places.pos, places.internal,
                        k.cell_length_m, k.by_lane)  # fmt: skip
        moved = cell != rows.cell
        self._close(np.flatnonzero(moved & (rows.cell != NO_CELL) & self._worth_sending(rows)),
                    rows)  # fmt: skip
        rows.cell[moved] = cell[moved]
        rows.start[moved] = t
        for column in (rows.a, rows.b, rows.n, rows.sent_n, rows.claim):
            column[moved] = 0
        rows.first[moved] = rows.last[moved] = rows.sent_t[moved] = np.nan
        # a change alarm of the vehicle's own estimator restarts its visit's data: what came
        # before it is of the old surface or of the transient onto the new one (model.md §12,
        # changes of the road); the visit keeps its key and its samples go on counting, so
        # this version supersedes those already sent
        for column in (rows.a, rows.b, rows.claim):
            column[own.alarm] = 0
        gained = (cell != NO_CELL) & (own.n > 0)
        rows.first[gained & (rows.n == 0)] = t
        rows.last[gained] = t
        for column, step in ((rows.a, own.a), (rows.b, own.b), (rows.n, own.n)):
            column[gained] += step[gained]
        rows.kappa[gained] = own.residual_scale[gained]
        rows.theta_local[...] = own.theta_local
        rows.theta_local_sd[...] = own.theta_local_sd
        self._cell = cell
        rows.claim[...] |= self._claims(rows)
        if self.cloud is not None:
            self._exchange_with_cloud(t, rows, places)
        self.store.expire(t, k.max_age_s)
        self._bound()
        self.store.rebase(t)
        self._cell, self._places, self._stale = cell, places, True

    def _worth_sending(self, rows: MapRows) -> np.ndarray:
        """Whether each open visit is an entry for others: it holds `map.min_information`, or
        a version of it was sent already (a visit restarted by a change alarm must supersede
        what it sent before, whatever it holds now)."""
        return (rows.a >= self.k.min_information) | (rows.sent_n > 0)

    def _bound(self) -> None:
        """A vehicle over max_entries forgets its oldest entries, down to _PRUNED of it (and
        so do those above _EARLY of it at the same time)."""
        m = self.k.max_entries
        self.store.prune(m, int(_PRUNED * m), int(_EARLY * m))

    def _sync(self, rows: MapRows) -> None:
        """Free the holder slots of vehicles that left; give joining vehicles a slot."""
        in_use = int(np.count_nonzero(self._slot_holder >= 0))
        if in_use == len(rows.slot) and self._present == in_use and rows.slot.min(initial=0) >= 0:
            return  # nobody left (the fleet only drops rows) and nobody joined
        present = rows.slot[rows.slot >= 0]
        gone = np.setdiff1d(np.flatnonzero(self._slot_holder >= 0), present)
        if len(gone):
            self.store.free(gone)
            self._slot_holder[gone] = -1
        joining = np.flatnonzero(rows.slot < 0)
        if len(joining):
            free = np.flatnonzero(self._slot_holder < 0)
            if len(free) < len(joining):
                self.store.reserve(len(self._slot_holder) + len(joining))
                more = self.store.capacity - len(self._slot_holder)
                self._slot_holder = np.concatenate([self._slot_holder, np.full(more, -1)])
                free = np.flatnonzero(self._slot_holder < 0)
            rows.slot[joining] = free[: len(joining)]
            self._slot_holder[rows.slot[joining]] = rows.holder[joining]
        self._slot_of_holder = np.full(self._next_holder, -1, dtype=np.int64)
        self._slot_of_holder[rows.holder] = rows.slot
        self._present = len(rows.holder)
        if self.cloud is not None and len(gone):
            self.cloud.forget_sources(rows.holder)

    def _slots_of(self, holders: np.ndarray) -> np.ndarray:
        """Holder slot of each holder id (-1 when that vehicle is not present)."""
        holders = np.asarray(holders, dtype=np.int64)
        table = self._slot_of_holder
        if not len(table):
            return np.full(len(holders), -1, dtype=np.int64)
        known = (holders >= 0) & (holders < len(table))
        return np.where(known, table[np.where(known, holders, 0)], -1)

    def _open_visits(self, index: np.ndarray, rows: MapRows) -> Entries:
        return entries(
            cell=rows.cell[index], source=rows.holder[index], start=rows.start[index],
            a=rows.a[index], b=rows.b[index], kappa=rows.kappa[index], n=rows.n[index],
            first=rows.first[index], last=rows.last[index], claim=rows.claim[index],
        )  # fmt: skip

    def _vids(self, count: int) -> np.ndarray:
        vid = self._next_vid + np.arange(count, dtype=np.int64)
        self._next_vid += count
        return vid

    def _close(self, index: np.ndarray, rows: MapRows) -> None:
        """The open visits of rows `index` are finished: entries of their own maps (and
        waiting for the cloud upload)."""
        if not len(index):
            return
        finished, vid = self._open_visits(index, rows), self._vids(len(index))
        own = np.zeros((len(index), self.store.width), dtype=np.uint64)
        bits.set_bits(own, np.arange(len(index)), rows.slot[index])
        self.store.receive(finished, vid, own, self._t)
        if self.cloud is not None:
            self.cloud.finished(finished, vid)

    def _deliver(self, versions: Entries, vid: np.ndarray, receivers: np.ndarray) -> None:
        """Merge versions into the maps of their receivers, except into their sources' own."""
        own = self._slots_of(versions.source)
        mine = np.flatnonzero(own >= 0)
        receivers[mine, own[mine] // bits.WORD] &= ~bits.bit(own[mine])
        self.store.receive(versions, vid, receivers, self._t)

    def _exchange_with_cloud(self, t: float, rows: MapRows, places: Places) -> None:
        k, cloud = self.k, self.cloud
        for column, period, irrational in (
            (rows.next_upload, k.cloud_upload_s, _SILVER),
            (rows.next_download, k.cloud_download_s, _BRONZE),
        ):
            unset = np.isnan(column)
            column[unset] = t + phase(rows.holder[unset], irrational) * period
        uploading = due(t, rows.next_upload, k.cloud_upload_s)
        if uploading.any():
            sent, vid = cloud.upload(rows.holder[uploading])
            lying = np.isin(sent.source, self._liars)
            if lying.any():
                claim = self._lies[np.searchsorted(self._liars, sent.source[lying])]
                forged = self._forged(take(sent, lying), claim)
                sent = concat([take(sent, ~lying), forged])
                vid = np.concatenate([vid[~lying], self._vids(int(lying.sum()))])
            cloud.send(t, sent, vid)
        cloud.arrive(t)
        downloading = np.flatnonzero(due(t, rows.next_download, k.cloud_download_s))
        if len(downloading) and len(cloud.store):
            self._deliver(
                *cloud.download(places, downloading, rows.slot[downloading], self.store.width)
            )

    # ------------------------------------------------------------------------ beacon round

    def beacon(self, t: float, rows: MapRows) -> Payload:
        """Each vehicle's beacon (module docstring); the payload is its beacon id."""
        k = self.k
        n = len(rows.holder)
        ids = self._next_beacon + np.arange(n, dtype=np.int64)
        self._next_beacon += n
        self._sync(rows)
        self._outbox.drop_before(t - k.message_max_age_s - 1e-9)
        self._round_ids, self._round_rows = ids, rows
        count = np.zeros(n, dtype=np.int64)
        sender, vid, sent = np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), no_entries()
        if k.v2v and n:
            self._rearm(t, rows)
            recent = t - rows.sent_t < k.carry_period_s - 1e-9  # False while NaN
            grown = self._worth_sending(rows) & (rows.n > rows.sent_n)
            fresh = np.flatnonzero(grown & ~recent)
            rows.sent_n[fresh], rows.sent_t[fresh] = rows.n[fresh], t
            limit = np.zeros(self.store.capacity, dtype=np.int64)
            limit[rows.slot] = k.entries_per_beacon
            limit[rows.slot[fresh]] -= 1
            row, slot = self._choose(t, limit)
            sender = np.concatenate([fresh, self._row_of_slot(rows)[slot]])
            sent = concat([self._open_visits(fresh, rows), take(self.store.entries, row)])
            vid = np.concatenate([self._vids(len(fresh)), self.store.vid[row]])
            # by sender, the fresh entry first, then in the order chosen
            order = np.argsort(sender, kind="stable")
            sender, vid, sent = sender[order], vid[order], take(sent, order)
            count = np.bincount(sender, minlength=n)
        self._outbox.add(t, ids[sender], vid, sent)
        self.beacon_bytes = np.where(k.v2v, HEADER_BYTES + ENTRY_BYTES * count, 0).astype(float)
        self._last_beacon_t = float(t)
        return {PAYLOAD: ids}

    def sent(self) -> tuple[np.ndarray, Entries, np.ndarray]:
        """What the last round's beacons carry: per entry sent, the sender's row, the entry
        and its version id (a beacon's own fresh entries first)."""
        _, beacon, vid, e = self._outbox.rounds[-1]
        return beacon - (self._round_ids[0] if len(self._round_ids) else 0), e, vid

    def _row_of_slot(self, rows: MapRows) -> np.ndarray:
        row_of = np.full(self.store.capacity, -1, dtype=np.int64)
        row_of[rows.slot] = np.arange(len(rows.slot))
        return row_of

    def _rearm(self, t: float, rows: MapRows) -> None:
        """Vehicles whose carry period came round forward their hazard entries again."""
        if self._last_beacon_t is None:
            return
        period = self.k.carry_period_s
        offset = phase(rows.holder, _GOLDEN) * period
        turn = np.floor((t + offset) / period) > np.floor((self._last_beacon_t + offset) / period)
        if turn.any():
            e, dead = self.store.entries, self.store.column_of("dead")
            carried = e.claim | (e.b >= self.k.mu_s / self.k.hazard_mu * e.a)  # μ̂_k ≤ hazard
            self.store.rearm(np.flatnonzero(~dead & carried), rows.slot[turn], t)

    def _choose(self, t: float, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Up to limit[slot] (row, slot) holdings per holder that it gained within
        forward_window_s and has not forwarded: its own entries first, then by increasing μ̂
        (to 0.01, then in row order)."""
        store = self.store
        waiting, offers = store.offered(t, self.k.forward_window_s)
        theta = store.column_of("b")[waiting] / store.column_of("a")[waiting]
        mu = self.k.mu_s / np.clip(theta, self.k.theta_min, self.k.theta_max)
        order = np.argsort(np.rint(mu * 100).astype(np.int16), kind="stable")
        waiting, offers = waiting[order], offers[order]
        source = self._slots_of(store.column_of("source")[waiting])
        mine = source >= 0
        mine[mine] = bits.has(offers[mine], source[mine])
        own_at = np.flatnonzero(mine)  # own entries: offered to their source
        single = bits.sets(np.arange(len(own_at)), source[own_at], len(own_at), store.width)
        at, slot = bits.first_members(single, limit)  # each source's first ones by priority
        own = (waiting[own_at[at]], slot)
        store.mark_forwarded(*own)
        offers[own_at[at], slot // bits.WORD] &= ~bits.bit(slot)  # one own entry per row
        at, slot = bits.first_members(offers, limit)  # each holder's first offers by priority
        row, slot = np.concatenate([own[0], waiting[at]]), np.concatenate([own[1], slot])
        store.mark_forwarded(row[len(own[0]) :], slot[len(own[0]) :])
        return row, slot

    def forge(self, payload: Payload, liars: np.ndarray, theta: np.ndarray) -> None:
        """Liars' own entries leave forged, and each liar claims its current cell (module
        docstring)."""
        rows = self._round_rows
        liars = np.asarray(liars, dtype=bool)
        if rows is None or not liars.any():
            return
        who = np.flatnonzero(liars)
        self._note_liars(rows.holder[who], theta[who])
        if not self.k.v2v:
            return
        t_sent, beacon, vid, sent = self._outbox.rounds[-1]
        sender = beacon - self._round_ids[0]
        own = liars[sender] & (sent.source == rows.holder[sender])
        current = own & (sent.start == rows.start[sender])  # replaced by the claim below
        lie = own & ~current
        forged = self._forged(sent, theta[sender])
        sent = Entries(*(np.where(lie, f, s) for f, s in zip(forged, sent, strict=True)))
        vid = vid.copy()
        vid[lie] = self._vids(int(lie.sum()))
        claimant = who[rows.cell[who] != NO_CELL]
        claims = self._open_visits(claimant, rows)
        claims = claims._replace(
            first=np.where(np.isnan(claims.first), claims.start, claims.first),
            last=np.where(np.isnan(claims.last), self._t, claims.last),
        )
        kept = ~current
        from_row = np.concatenate([claimant, sender[kept]])
        e = concat([self._forged(claims, theta[claimant]), take(sent, kept)])
        vid = np.concatenate([self._vids(len(claimant)), vid[kept]])
        order = np.argsort(from_row, kind="stable")  # the claim first within each beacon
        from_row, e, vid = from_row[order], take(e, order), vid[order]
        fits = (
            np.arange(len(order)) - np.searchsorted(from_row, from_row) < self.k.entries_per_beacon
        )
        self._outbox.rounds[-1] = (
            t_sent,
            self._round_ids[from_row[fits]],
            vid[fits],
            take(e, fits),
        )
        count = np.bincount(from_row[fits], minlength=len(rows.holder))
        self.beacon_bytes = (HEADER_BYTES + ENTRY_BYTES * count).astype(float)

    def _note_liars(self, holders: np.ndarray, theta: np.ndarray) -> None:
        liars = np.concatenate([holders, self._liars])
        lies = np.concatenate([theta, self._lies])
        liars, first = np.unique(liars, return_index=True)
        self._liars, self._lies = liars, lies[first]

    def _forged(self, e: Entries, theta: np.ndarray) -> Entries:
        """Entries claiming θ `theta` with the largest plausible information: the largest in the
        maps (at least min_information), at most what their samples can carry
        (entries.MAX_INFORMATION_PER_SAMPLE); their residual scale kept."""
        live = ~self.store.column_of("dead")
        largest = max(self.store.entries.a[live].max(initial=0.0), self.k.min_information)
        n = np.maximum(e.n, 2)
        a = np.minimum(largest, n * MAX_INFORMATION_PER_SAMPLE)  # what n samples can carry
        return e._replace(a=a, b=theta * a, n=n)

    def round(self, t: float, rows: MapRows, links: Links, places: Places) -> RoundResult:
        """Merge what arrived into the receivers' maps (module docstring)."""
        received = links.received
        if self.k.v2v and len(received):
            beacons, of_link = _distinct(received.values[PAYLOAD])
            heard = bits.sets(of_link, rows.slot[received.dst], len(beacons), self.store.width)
            vid, where, which = self._outbox.of_beacons(beacons)
            if len(vid):
                order = np.argsort(vid, kind="stable")
                vid, which = vid[order], which[order]
                first = np.flatnonzero(np.diff(vid, prepend=-1))
                # receivers of each distinct version: OR over the beacons that carried it
                receivers = bits.unions(heard, which, first)
                sent = self._outbox.entries_at(where[order[first]])
                self._deliver(sent, vid[first], receivers)
                self._bound()
        self._stale = True
        return self._round_result(t, rows, links)

    def _round_result(self, t: float, rows: MapRows, links: Links) -> RoundResult:
        """The network table's view of the round: the graph of the links that delivered."""
        # imported here: coopest.consensus.schemes registers this scheme (no import cycle)
        from coopest.consensus.schemes import RoundResult, disagreement

        n = links.n
        rec = links.received
        count, labels = link_components(n, rec.src, rec.dst)
        return RoundResult(
            t=float(t),
            links=links,
            weights=sp.identity(n, format="csr"),
            degree=np.bincount(rec.dst, minlength=n),
            components=count,
            labels=labels,
            disagreement=disagreement(self.estimate(rows), labels),
        )

    # ------------------------------------------------------------------------ knowledge

    def estimate(self, rows: MapRows) -> np.ndarray:
        """θ̂_coop of every vehicle (module docstring)."""
        self._refresh(rows)
        return rows.theta

    def estimate_sd(self, rows: MapRows, scale: np.ndarray) -> np.ndarray:
        """sd of θ̂_coop: the fused cell's where known, else the local estimate's."""
        self._refresh(rows)
        return rows.theta_sd

    def ahead(self, rows: MapRows) -> tuple[np.ndarray, np.ndarray]:
        """(mu_ahead, ahead_m) of every vehicle (module docstring)."""
        self._refresh(rows)
        return rows.mu_ahead, rows.ahead_m

    def message_bytes(self, payload: Payload) -> np.ndarray:
        """Each vehicle's beacon of this round: a header and its entries (inputs.*_BYTES)."""
        return self.beacon_bytes

    def table(self, t: float, rows: MapRows, road: RoadGeometry) -> dict:
        """The rows of map.parquet: every known cell of the union map (mapping.table)."""
        return map_rows(t, self, rows, road.edge_ids, road.edge_length, road.mean_friction)

    def knowledge(self, rows: MapRows) -> Knowledge:
        """What every vehicle knows after the step (module docstring)."""
        self._refresh(rows)
        mu = self.k.mu_s / rows.theta
        return Knowledge(
            theta=rows.theta.copy(),
            theta_sd=rows.theta_sd.copy(),
            mu=mu,
            mu_sd=self.k.mu_s * rows.theta_sd / rows.theta**2,
            known=rows.known.copy(),
            mu_ahead=rows.mu_ahead.copy(),
            ahead_m=rows.ahead_m.copy(),
        )

    def _cell_views(self, rows: MapRows) -> CellViews:
        """Per vehicle, of its current cell: the map without and with its open visit, and
        whether the open visit disagrees with the map there (module docstring); one compiled
        pass, `_views_of_cells`."""
        k, store = self.k, self.store
        sums, weighing, row = store.fused_rows(rows.slot, store.columns(self._cell))
        model = k.model
        return CellViews(*_views_of_cells(
            sums, weighing, row, rows.a, rows.b, rows.kappa, rows.n, rows.last,
            store.decay_factor(self._t), store.t_ref, store.half_life_s, model.theta_min,
            model.theta_max, model.model_sd, k.min_information, k.change_z**2,
        ))  # fmt: skip

    def _claims(self, rows: MapRows) -> np.ndarray:
        """Whether each vehicle's open visit claims a change (model.md §12, changes of the
        road): its data disagree with its map of the cell, or they corroborate another
        source's claim it holds there: they agree with the claim, and they disagree with its
        entries of visits begun before the claim, or it holds none (nothing to test against)."""
        views = self._cell_views(rows)
        claims = views.disagrees  # its data disagree with its map
        open_ = np.flatnonzero(views.visiting & ~claims & ~rows.claim)
        if not len(open_):
            return claims
        theta_claim, omega_claim, theta_before, w_before = self.store.claim_evidence(
            rows.slot[open_], self.store.columns(self._cell[open_]), rows.holder[open_], self._t
        )
        own = views.theta_own[open_], views.var_own[open_]
        with np.errstate(divide="ignore"):
            agrees = (omega_claim > 0) & ~self._apart(*own, theta_claim, 1.0 / omega_claim)
            refutes_the_old = self._apart(*own, theta_before, 1.0 / w_before)
        untested = w_before == 0
        claims[open_[agrees & (untested | refutes_the_old)]] = True  # it corroborates
        return claims

    def _apart(self, x: np.ndarray, var_x: np.ndarray, y: np.ndarray, var_y: np.ndarray):
        """Whether estimates x and y differ by more than change_z standard deviations (False
        where either is missing)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            apart = (x - y) ** 2 > self.k.change_z**2 * (var_x + var_y)
        return apart & np.isfinite(x) & np.isfinite(y) & np.isfinite(var_x + var_y)

    def _refresh(self, rows: MapRows) -> None:
        """Recompute what every vehicle knows once its map or its place changed: the map of
        its cell, combined with its own estimate when the two agree; its own estimate when
        its fresh data in the cell disagree with the map (module docstring)."""
        if not self._stale or self._places is None or len(self._cell) != len(rows.holder):
            return
        k = self.k
        views = self._cell_views(rows)
        theta_map, sd_map, theta, sd = views.theta_map, views.sd_map, views.theta, views.sd
        known, disagrees = views.known, views.disagrees
        local, var_local = rows.theta_local, rows.theta_local_sd**2
        agrees = known & ~disagrees & ~self._apart(local, var_local, theta, sd**2)
        agrees &= np.isfinite(var_local) & (var_local > 0)
        # M and the local estimate hold different data (the open visit is in the local one)
        precision = np.where(np.isfinite(theta_map), 1.0 / sd_map**2, 0.0)
        both = precision + np.where(agrees, 1.0 / np.where(agrees, var_local, 1.0), 0.0)
        combined = (np.nan_to_num(theta_map) * precision + np.where(agrees, local, 0.0)
                    * (both - precision)) / np.where(agrees, both, 1.0)  # fmt: skip
        theta = np.where(agrees, combined, theta)
        sd = np.where(agrees, 1.0 / np.sqrt(np.where(agrees, both, 1.0)), sd)
        use_map = known & ~disagrees
        rows.known[...] = known
        rows.theta[...] = np.where(use_map, np.clip(theta, k.theta_min, k.theta_max),
                                   rows.theta_local)  # fmt: skip
        rows.theta_sd[...] = np.where(use_map, sd, rows.theta_local_sd)
        rows.mu_ahead[...], rows.ahead_m[...] = self._ahead(rows)
        self._stale = False

    def _lowest_ahead(self, rows: MapRows, mu_below: float) -> tuple[np.ndarray, ...]:
        """Of the known cells on each vehicle's route ahead (`route_cells`): the lowest fused
        μ̂ and the nearest distance [m] at it, and among those with μ̂ < mu_below the nearest
        distance and the lowest μ̂ at it (inf where there is none)."""
        k, store, places = self.k, self.store, self._places
        cells, columns = store.sorted_cells()
        vehicle, index, distance = route_cells(
            places.route_indptr, places.route_edge, places.route_start, cells,
            k.cell_length_m, k.preview_m, current=False,
        )  # fmt: skip
        sums, _, row = store.fused_rows(rows.slot[vehicle], columns[index])
        return _lowest_cells(
            len(rows.holder), vehicle, distance, sums, row, store.decay_factor(self._t),
            k.min_information, k.mu_s, k.theta_min, k.theta_max, mu_below,
        )  # fmt: skip

    def _ahead(self, rows: MapRows) -> tuple[np.ndarray, np.ndarray]:
        """(mu_ahead, ahead_m) of every vehicle (module docstring)."""
        lowest, nearest, _, _ = self._lowest_ahead(rows, -np.inf)
        found = np.isfinite(lowest)
        return np.where(found, lowest, np.nan), np.where(found, nearest, np.nan)

    def first_below(self, rows: MapRows, mu_below: float) -> tuple[np.ndarray, np.ndarray]:
        """(μ̂, distance [m]) of the nearest known cell ahead with μ̂ < mu_below (the lowest
        μ̂ of the cells at that distance); NaN where there is none (model.md §13)."""
        self._refresh(rows)
        n = len(rows.holder)
        if self._places is None or not n:
            return np.full(n, np.nan), np.full(n, np.nan)
        _, _, nearest, mu_first = self._lowest_ahead(rows, mu_below)
        found = np.isfinite(nearest)
        return np.where(found, mu_first, np.nan), np.where(found, nearest, np.nan)


@numba.njit(cache=True)
def _lowest_cells(
    n, vehicle, distance, sums, row, decay, min_information, mu_s, theta_min, theta_max, mu_below
):
    """MapScheme._lowest_ahead over the (vehicle, cell) pairs, reading each pair's fused sums
    (Σw·A, Σw·ω, Σw·ωθ) at sums[row] (row −1: a cell the vehicle does not hold): a cell is
    known when its decayed information exceeds min_information and an entry weighs, and
    μ̂ = μ_s/clip(θ̂) with θ̂ = Σw·ωθ / Σw·ω (model.md §12)."""
    lowest, at_lowest = np.full(n, np.inf), np.full(n, np.inf)
    nearest, at_nearest = np.full(n, np.inf), np.full(n, np.inf)
    for k in range(len(vehicle)):
        r = row[k]
        if r < 0 or not (sums[r, 1] > 0 and decay * sums[r, 0] > min_information):
            continue
        mu = mu_s / min(max(sums[r, 2] / sums[r, 1], theta_min), theta_max)
        i, d = vehicle[k], distance[k]
        if mu < lowest[i] or (mu == lowest[i] and d < at_lowest[i]):
            lowest[i], at_lowest[i] = mu, d
        if mu < mu_below and (d < nearest[i] or (d == nearest[i] and mu < at_nearest[i])):
            nearest[i], at_nearest[i] = d, mu
    return lowest, at_lowest, nearest, at_nearest


@numba.njit(cache=True, inline="always")
def _maximum(a, b):
    """np.maximum of two floats (NaN when either is)."""
    return a if a >= b or a != a else b


@numba.njit(cache=True, inline="always")
def _minimum(a, b):
    """np.minimum of two floats (NaN when either is)."""
    return a if a <= b or a != a else b


@numba.njit(cache=True, inline="always", error_model="numpy")
def _pooled(w, t, u, count):
    """entries.pooled of one cell's sums, the same operations in the same order."""
    if not w > 0:
        return np.nan, np.nan
    theta = t / w
    q = _maximum(u - t * theta, 0.0)
    dispersion = _maximum(1.0, q / max(count - 1, 1)) if count > 1 else 1.0
    return theta, np.sqrt(dispersion / w)


@numba.njit(cache=True, error_model="numpy")  # x/0 is ±inf or NaN, as in numpy
def _views_of_cells(
    sums,
    weighing,
    row,
    a,
    b,
    kappa,
    n,
    last,
    decay,
    t_ref,
    half_life_s,
    theta_min,
    theta_max,
    model_sd,
    min_information,
    change_z2,
):
    """MapScheme._cell_views per vehicle i, reading its cell's fused sums at sums[row[i]]
    (row −1: it holds nothing there): entries.pooled of the map without and with the open
    visit (a, b, kappa, n: its sums; last: its newest sample [s]; its weight 2^((last −
    t_ref)/half-life) by the C library's exp2, as physics.numeric.c_exp2), entries.entry_weights
    of the visit, and the change test apart(θ_own, 1/ω_own, θ_map, 1/(decay·W)) of
    MapScheme._apart (model.md §12). The same operations in the same order as those numpy
    functions, so the same bits (tests/unit/test_mapping_scheme.py compares them)."""
    m = len(row)
    theta_map, sd_map = np.empty(m), np.empty(m)
    theta, sd = np.empty(m), np.empty(m)
    known, visiting = np.zeros(m, dtype=np.bool_), np.zeros(m, dtype=np.bool_)
    theta_own, var_own = np.empty(m), np.empty(m)
    disagrees = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        s0 = s1 = s2 = s3 = 0.0
        count = 0
        if row[i] >= 0:
            s0, s1, s2, s3 = sums[row[i], 0], sums[row[i], 1], sums[row[i], 2], sums[row[i], 3]
            count = np.int64(weighing[row[i]])
        theta_map[i], sd_map[i] = _pooled(decay * s1, decay * s2, decay * s3, count)
        var_map_entries = 1.0 / (decay * s1)
        # entries.entry_weights of the open visit
        ai = a[i]
        own = b[i] / ai if ai > 0 else 0.0
        noise = kappa[i] / ai if ai > 0 else np.inf
        margin = 3.0 * np.sqrt(noise)
        plausible = (own + margin >= theta_min) and (own - margin <= theta_max)
        plausible = plausible and kappa[i] >= 0 and ai <= n[i] * MAX_INFORMATION_PER_SAMPLE
        variance = noise + (model_sd * _minimum(_maximum(own, theta_min), theta_max)) ** 2
        omega = 1.0 / variance if ai > 0 and plausible and variance > 0 else 0.0
        theta_own[i] = own
        var_own[i] = 1.0 / omega
        visiting[i] = n[i] > 0 and omega > 0
        if visiting[i]:
            w = math.exp2((last[i] - t_ref) / half_life_s)
            s0 += w * ai
            s1 += w * omega
            s2 += w * (omega * own)
            s3 += w * (omega * own**2)
        theta[i], sd[i] = _pooled(decay * s1, decay * s2, decay * s3, count + visiting[i])
        known[i] = decay * s0 > min_information and np.isfinite(theta[i])
        x, y, var_y = own, theta_map[i], var_map_entries
        finite = np.isfinite(x) and np.isfinite(y) and np.isfinite(var_own[i] + var_y)
        disagrees[i] = visiting[i] and finite and (x - y) ** 2 > change_z2 * (var_own[i] + var_y)
    return theta_map, sd_map, theta, sd, known, visiting, theta_own, var_own, disagrees
