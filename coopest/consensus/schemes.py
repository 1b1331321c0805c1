"""Cooperation schemes (model.md §7): how the fleet combines its estimates over the graphs of
the beacon rounds, behind one interface (:class:`Scheme`).

Each scheme keeps its per-vehicle state in a row table of its own (a NamedTuple of (n,)
arrays that the fleet stores and compacts; only the scheme writes it, except the RLS bank it
lends to the on-board estimator, see :meth:`Scheme.adapted_bank`). Per beacon round the loop
calls

    payload = scheme.beacon(t, rows)                  # what every vehicle broadcasts
    scheme.forge(payload, liars, lying_theta)         # lying broadcasters (sensors.faults)
    links = radio.exchange(t, uids, positions, rng, payload=payload)
    result = scheme.round(t, rows, links, places)     # combine what arrived

and at every step ``scheme.estimate(rows)`` is the cooperative θ̂ of every vehicle (the
``theta_coop`` column of the vehicles table).

Schemes (``consensus.scheme``), both over the same W(k):

- ``paper`` — the source paper's windows of 1/window_hz. A consensus variable x is iterated
  every round; at each window boundary (handled in `beacon`, before anything is sent) the
  cooperative estimate becomes the value x reached over the window, x restarts from the
  vehicles' LSPI estimates and LSPI restarts from the cooperative estimate with P = P0.
- ``diffusion`` — adapt-then-combine every round, no resets: each vehicle's RLS bank adapts
  on its own data at every substep, and after each round θ̂ ← W θ̂ (``plain``), or the
  information pair Ω = 1/P, q = θ̂/P is combined with θ̂ = q/Ω, P = 1/Ω (``information``),
  within the estimator's θ bounds and P clamps.

With ``consensus.resilient_f`` = F > 0 both combine with W-MSR (coopest.consensus.resilient,
model.md §15): each vehicle leaves out up to F received values above its own and F below (on
θ̂, or on θ = q/Ω of the information pairs), their weights staying with it, in every iteration.

Every weight design is symmetric, so a link is used only if it delivered both ways in the round
(and, with ``link_filter = "same_segment"``, only between vehicles on the same road segment):
W(k) is then doubly stochastic and, with fresh values (ideal radio, latency within the round),
the average of every connected component is preserved exactly. The first of the
`iterations_per_round` iterations uses the value each vehicle received from each neighbour
(stale when it was late); further iterations exchange over the same links without loss.

Adding a scheme: a class with the methods of :class:`Scheme` and an ``of(experiment)``
constructor, registered in :data:`SCHEMES` (docs/architecture.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from coopest.consensus.inputs import OwnData, Places, RoadGeometry, segment_ids
from coopest.consensus.resilient import kept_edges
from coopest.consensus.weights import row_sums, weight_matrix
from coopest.estimation.rls import RlsBank, estimate, shared_information, theta_sd
from coopest.mapping.scheme import MapScheme
from coopest.network.graph import connected_components
from coopest.network.radio import Links, Reception

if TYPE_CHECKING:
    from coopest.config import Experiment

Payload = dict[str, np.ndarray]
_WINDOW_EPS = 1e-6  # tolerance on t·window_hz when locating window boundaries
BEACON_HEADER_BYTES = 16  # sender id, time stamp, flags of every beacon


@dataclass(frozen=True)
class RoundResult:
    """What one round did: the used graph's weights W(k) and the network-table statistics.

    `degree` (n,) is each vehicle's degree in the used graph, `labels` its component;
    `disagreement` is max_i |x_i − mean_c(x)| over each component c, then the max, of the
    consensus variable after the round (θ̂ for diffusion, x for paper).
    """

    t: float
    links: Links
    weights: sp.csr_matrix
    degree: np.ndarray
    components: int
    labels: np.ndarray
    disagreement: float

    @property
    def stats(self) -> dict[str, float | int]:
        """One row of the network table (without t)."""
        n = len(self.degree)
        return {
            **self.links.stats,
            "used_links": int(self.degree.sum()) // 2,
            "components": self.components,
            "mean_degree": float(self.degree.mean()) if n else math.nan,
            "min_degree": int(self.degree.min()) if n else 0,
            "disagreement": self.disagreement,
            "min_self_weight": float(self.weights.diagonal().min()) if n else math.nan,
        }


@runtime_checkable
class Scheme(Protocol):
    """A cooperation scheme over the beacon rounds (module docstring)."""

    looks_ahead: bool  # it needs each vehicle's route ahead in its Places (a cost of the loop)

    def new_rows(self, n: int) -> Any:
        """The scheme's row table for `n` vehicles joining (at the prior)."""

    def adapted_bank(self, rows: Any) -> RlsBank | None:
        """The RLS bank that every vehicle adapts on its own data at every substep (the
        on-board estimator updates it in place), or None."""

    def adapt(self, t: float, rows: Any, own: OwnData, places: Places) -> None:
        """After every SUMO step: what each vehicle learnt itself in it, and where it is."""

    def beacon(self, t: float, rows: Any) -> Payload:
        """Start the round at time t [s]; the payload every vehicle broadcasts."""

    def forge(self, payload: Payload, liars: np.ndarray, theta: np.ndarray) -> None:
        """Make the `liars` (bool per row) broadcast the road factor `theta` instead."""

    def round(self, t: float, rows: Any, links: Links, places: Places) -> RoundResult:
        """Combine what arrived in the round (`links`, carrying this round's payload)."""

    def estimate(self, rows: Any) -> np.ndarray:
        """The cooperative θ̂ of every vehicle."""

    def estimate_sd(self, rows: Any, scale: np.ndarray) -> np.ndarray:
        """The standard deviation of :meth:`estimate` (NaN where the scheme has none), given
        each vehicle's residual scale κ (model.md §11)."""

    def ahead(self, rows: Any) -> tuple[np.ndarray, np.ndarray]:
        """(mu_ahead, ahead_m): the lowest μ̂ the vehicle knows on its route ahead and the
        distance to it [m]; NaN where it knows nothing ahead (model.md §12)."""

    def first_below(self, rows: Any, mu_below: float) -> tuple[np.ndarray, np.ndarray]:
        """(μ̂, distance [m]) of the nearest cell ahead the vehicle knows to have μ̂ below
        `mu_below`; NaN where it knows of none (model.md §13)."""

    def message_bytes(self, payload: Payload) -> np.ndarray:
        """The size [bytes] of each vehicle's beacon of this round."""

    def table(self, t: float, rows: Any, road: RoadGeometry) -> dict | None:
        """The scheme's own table of what the fleet knows (map.parquet), or None."""


class ConsensusConstants(NamedTuple):
    """What every consensus-based scheme needs (model.md §5, §7)."""

    weights: str  # weight design (coopest.consensus.weights.WEIGHT_DESIGNS)
    alpha: float | None  # edge weight of the `constant` design
    same_segment: bool  # use links only within a road segment
    segment_length_m: float  # cell length of a segment along an edge (0 = whole edge)
    iterations: int  # consensus iterations per round
    theta0: float  # prior θ0 of a joining vehicle
    p0: float  # prior covariance P0
    theta_min: float  # projection bounds [θ1, θ2]
    theta_max: float
    p_min: float  # covariance clamps
    p_max: float
    window_hz: float  # f_PI, the paper scheme's LSPI window rate [Hz]
    information: bool  # diffusion: combine the information pair (else θ̂ itself)
    model_sd: float  # ε, relative model error of an estimate (model.md §11)
    resilient_f: int  # F of W-MSR: values left out above and below one's own (model.md §15)

    @classmethod
    def of(cls, exp: Experiment) -> ConsensusConstants:
        c, e = exp.consensus, exp.estimator
        if c.weights == "constant" and c.alpha is None:
            raise ValueError("the constant weight design needs an edge weight α")
        return cls(
            weights=c.weights,
            alpha=c.alpha,
            same_segment=c.link_filter == "same_segment",
            segment_length_m=c.segment_length_m,
            iterations=c.iterations_per_round,
            theta0=exp.theta0,
            p0=e.p0,
            theta_min=e.theta_min,
            theta_max=e.theta_max,
            p_min=e.p_min,
            p_max=e.p_max,
            window_hz=c.window_hz,
            information=c.weighting == "information",
            model_sd=e.model_sd,
            resilient_f=c.resilient_f,
        )


class _VehicleConsensus:
    """What the schemes that combine vehicles' estimates share: they learn nothing from where
    a vehicle is beyond its segment, and know nothing about the road ahead."""

    looks_ahead = False

    def adapt(self, t: float, rows: Any, own: OwnData, places: Places) -> None:
        """The bank adapts on board, inside the kernel."""

    def ahead(self, rows: Any) -> tuple[np.ndarray, np.ndarray]:
        n = len(rows[0])
        return np.full(n, np.nan), np.full(n, np.nan)

    def first_below(self, rows: Any, mu_below: float) -> tuple[np.ndarray, np.ndarray]:
        return self.ahead(rows)

    def message_bytes(self, payload: Payload) -> np.ndarray:
        """A header and one 8-byte number per payload field (model.md §6)."""
        n = len(next(iter(payload.values()))) if payload else 0
        return np.full(n, BEACON_HEADER_BYTES + 8 * len(payload))

    def table(self, t: float, rows: Any, road: RoadGeometry) -> None:
        return None


class _RoundGraph:
    """W(k) over the links a symmetric design may use in a round, recomputed only when the
    used graph changed (fixed graphs keep their W, which matters for the SDP of `fdla`)."""

    def __init__(self, k: ConsensusConstants):
        self.k = k
        self._mixing: _Mixing | None = None

    def of_round(self, links: Links, places: Places) -> tuple[_Mixing, sp.csr_matrix, Payload]:
        """The mixing of this round, its used graph, and the received values on its links."""
        n = links.n
        segments = segment_ids(places, self.k.segment_length_m) if self.k.same_segment else None
        used = _used_links(links.received, n, segments)
        graph = _graph(links.received, used, n)
        held = {name: v[used] for name, v in links.received.values.items()}
        return self._mixing_for(graph), graph, held

    def result(
        self, t: float, links: Links, mixing: _Mixing, graph: sp.csr_matrix, x: np.ndarray
    ) -> RoundResult:
        count, labels = connected_components(graph)
        return RoundResult(
            t=float(t),
            links=links,
            weights=mixing.weights,
            degree=np.diff(graph.indptr),
            components=count,
            labels=labels,
            disagreement=disagreement(x, labels),
        )

    def _mixing_for(self, graph: sp.csr_matrix) -> _Mixing:
        last = self._mixing
        if not (
            last is not None
            and last.weights.shape == graph.shape
            and np.array_equal(last.graph_indptr, graph.indptr)
            and np.array_equal(last.graph_indices, graph.indices)
        ):
            w = weight_matrix(graph, self.k.weights, self.k.alpha)
            self._mixing = last = _Mixing.of(w, graph)
        return last


# ------------------------------------------------------------------------------- paper


class PaperRows(NamedTuple):
    """Per-vehicle state of the paper scheme."""

    theta_lspi: np.ndarray  # the window's LSPI estimate θ̂ (adapted on board)
    p_lspi: np.ndarray  # its covariance P
    prior_lspi: np.ndarray  # the prior it restarted from, θ_p, and its weight ω_p
    prior_weight_lspi: np.ndarray
    consensus: np.ndarray  # the consensus variable x of the window
    window_estimate: np.ndarray  # the cooperative estimate: x at the end of the last window


class PaperScheme(_VehicleConsensus):
    """The source paper's windowed LSPI + consensus (module docstring)."""

    def __init__(self, k: ConsensusConstants):
        self.k = k
        self._graph = _RoundGraph(k)
        self._window: int | None = None

    @classmethod
    def of(cls, exp: Experiment) -> PaperScheme:
        return cls(ConsensusConstants.of(exp))

    def new_rows(self, n: int) -> PaperRows:
        return PaperRows(
            theta_lspi=np.full(n, self.k.theta0),
            p_lspi=np.full(n, self.k.p0),
            prior_lspi=np.full(n, self.k.theta0),
            prior_weight_lspi=np.full(n, 1.0 / self.k.p0),
            consensus=np.full(n, self.k.theta0),
            window_estimate=np.full(n, self.k.theta0),
        )

    def adapted_bank(self, rows: PaperRows) -> RlsBank:
        return RlsBank(rows.theta_lspi, rows.p_lspi, rows.prior_lspi, rows.prior_weight_lspi)

    def beacon(self, t: float, rows: PaperRows) -> Payload:
        self._close_window(t, rows)
        return {"theta": rows.consensus.copy()}

    def forge(self, payload: Payload, liars: np.ndarray, theta: np.ndarray) -> None:
        payload["theta"][liars] = theta[liars]

    def round(self, t: float, rows: PaperRows, links: Links, places: Places) -> RoundResult:
        mixing, graph, held = self._graph.of_round(links, places)
        x = rows.consensus
        x[...] = mixing.apply(x, held["theta"], self.k.iterations, self.k.resilient_f)
        return self._graph.result(t, links, mixing, graph, x)

    def estimate(self, rows: PaperRows) -> np.ndarray:
        return rows.window_estimate

    def estimate_sd(self, rows: PaperRows, scale: np.ndarray) -> np.ndarray:
        """The window's consensus value carries no standard deviation of its own."""
        return np.full(len(rows.window_estimate), np.nan)

    def _close_window(self, t: float, rows: PaperRows) -> None:
        """At a window boundary: output x, restart x from LSPI, restart LSPI from the output."""
        window = math.floor(t * self.k.window_hz + _WINDOW_EPS)
        if self._window is None:  # first round: the first window starts from the LSPI values
            rows.consensus[...] = rows.theta_lspi
        elif window > self._window:
            k = self.k
            rows.window_estimate[...] = np.clip(rows.consensus, k.theta_min, k.theta_max)
            rows.consensus[...] = rows.theta_lspi
            rows.theta_lspi[...] = rows.window_estimate
            rows.p_lspi[...] = k.p0
            rows.prior_lspi[...] = rows.window_estimate
            rows.prior_weight_lspi[...] = 1.0 / k.p0
        self._window = window


# ------------------------------------------------------------------------------- diffusion


class DiffusionRows(NamedTuple):
    """Per-vehicle state of the diffusion scheme: its RLS bank, adapted on board and
    combined over the rounds."""

    theta: np.ndarray
    p: np.ndarray
    theta_prior: np.ndarray  # the prior the bank restarted from, θ_p, and its weight ω_p
    omega_prior: np.ndarray
    segment: np.ndarray  # int: road segment of the last round (−1 before the first)


class DiffusionScheme(_VehicleConsensus):
    """Adapt-then-combine diffusion, plain or on the information pair (module docstring)."""

    def __init__(self, k: ConsensusConstants):
        self.k = k
        self._graph = _RoundGraph(k)

    @classmethod
    def of(cls, exp: Experiment) -> DiffusionScheme:
        return cls(ConsensusConstants.of(exp))

    def new_rows(self, n: int) -> DiffusionRows:
        return DiffusionRows(
            theta=np.full(n, self.k.theta0),
            p=np.full(n, self.k.p0),
            theta_prior=np.full(n, self.k.theta0),
            omega_prior=np.full(n, 1.0 / self.k.p0),
            segment=np.full(n, -1, dtype=np.int64),
        )

    def adapted_bank(self, rows: DiffusionRows) -> RlsBank:
        return RlsBank(rows.theta, rows.p, rows.theta_prior, rows.omega_prior)

    def beacon(self, t: float, rows: DiffusionRows) -> Payload:
        if not self.k.information:
            return {"theta": rows.theta.copy()}
        # the information gained from data: the prior stays with its vehicle (model.md §11)
        omega, q = shared_information(self.adapted_bank(rows))
        return {"omega": omega, "q": q}

    def forge(self, payload: Payload, liars: np.ndarray, theta: np.ndarray) -> None:
        """A liar keeps its information Ω and sends q = θ_lie·Ω."""
        if "theta" in payload:
            payload["theta"][liars] = theta[liars]
        else:
            payload["q"][liars] = theta[liars] * payload["omega"][liars]

    def round(self, t: float, rows: DiffusionRows, links: Links, places: Places) -> RoundResult:
        k = self.k
        if k.same_segment:
            self._leave_segments(rows, segment_ids(places, k.segment_length_m))
        mixing, graph, held = self._graph.of_round(links, places)
        if not k.information:
            theta = mixing.apply(rows.theta, held["theta"], k.iterations, k.resilient_f)
            rows.theta[...] = np.clip(theta, k.theta_min, k.theta_max)
        else:
            omega, q = shared_information(self.adapted_bank(rows))
            omega, q = mixing.apply_pairs(omega, q, held["omega"], held["q"], k.iterations,
                                          k.resilient_f, rows.theta)  # fmt: skip
            rows.theta[...], rows.p[...] = estimate(rows.theta_prior, rows.omega_prior, omega, q, k)
        return self._graph.result(t, links, mixing, graph, rows.theta)

    def estimate(self, rows: DiffusionRows) -> np.ndarray:
        return rows.theta

    def estimate_sd(self, rows: DiffusionRows, scale: np.ndarray) -> np.ndarray:
        """sd(θ̂) = √(P·κ + (ε·θ̂)²) of the combined bank (model.md §11)."""
        return theta_sd(rows.theta, rows.p, scale, self.k)

    def _leave_segments(self, rows: DiffusionRows, segments: np.ndarray) -> None:
        """A vehicle that entered another road segment restarts its bank from its estimate
        with P0: the data it holds describe the road behind it (model.md §11)."""
        left = (rows.segment >= 0) & (rows.segment != segments)
        rows.segment[...] = segments
        rows.theta_prior[left] = rows.theta[left]
        rows.omega_prior[left] = 1.0 / self.k.p0
        rows.p[left] = self.k.p0


# The registry of `consensus.scheme`: name → class with `of(experiment)`.
SCHEMES: dict[str, type] = {"paper": PaperScheme, "diffusion": DiffusionScheme, "map": MapScheme}


def scheme_of(exp: Experiment) -> Scheme:
    """The cooperation scheme an experiment names."""
    return SCHEMES[exp.consensus.scheme].of(exp)


# ------------------------------------------------------------------------------- helpers


def disagreement(x: np.ndarray, labels: np.ndarray) -> float:
    """max over components c of max_{i ∈ c} |x_i − mean_c(x)| (model.md §10); 0 for no
    vehicle."""
    if not len(x):
        return 0.0
    size = np.bincount(labels)
    mean = np.bincount(labels, weights=x) / size
    return float(np.abs(x - mean[labels]).max())


@dataclass(frozen=True)
class _Mixing:
    """W split into self-weights and edge weights, the edges in the used graph's order."""

    weights: sp.csr_matrix
    graph_indptr: np.ndarray
    graph_indices: np.ndarray
    self_weight: np.ndarray
    edge_weight: np.ndarray

    @classmethod
    def of(cls, w: sp.csr_matrix, graph: sp.csr_matrix) -> _Mixing:
        n = w.shape[0]
        rows = np.repeat(np.arange(n), np.diff(w.indptr))
        diag = w.indices == rows
        return cls(
            weights=w,
            graph_indptr=graph.indptr.copy(),
            graph_indices=graph.indices.copy(),
            self_weight=w.data[diag],
            edge_weight=w.data[~diag],
        )

    def apply(self, x: np.ndarray, held: np.ndarray, iterations: int, f: int = 0) -> np.ndarray:
        """`iterations` of x ← W x (paper eq. 3); the first uses held[e], the value the
        receiver of edge e holds from its sender, the others the current values. With f > 0
        each iteration is a W-MSR update (module docstring)."""
        if not f:
            y = self.self_weight * x + row_sums(self.graph_indptr, self.edge_weight * held)
            for _ in range(iterations - 1):
                y = self.weights @ y
            return y
        y = x
        for _ in range(iterations):
            (y,) = self._combine(y, (y,), (held,), f)
            held = y[self.graph_indices]
        return y

    def apply_pairs(
        self, omega: np.ndarray, q: np.ndarray, held_omega: np.ndarray, held_q: np.ndarray,
        iterations: int, f: int, theta: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """`iterations` of (Ω, q) ← W (Ω, q); with f > 0 W-MSR on θ = q/Ω against each
        vehicle's own θ̂ `theta` (then its combined q/Ω), both of a pair left out together."""
        if not f:
            return (self.apply(omega, held_omega, iterations),
                    self.apply(q, held_q, iterations))  # fmt: skip
        own = theta
        for _ in range(iterations):
            with np.errstate(divide="ignore", invalid="ignore"):
                sent = np.where(held_omega > 0, held_q / held_omega, np.nan)
            omega, q = self._combine(own, (omega, q), (held_omega, held_q), f, sent)
            held_omega, held_q = omega[self.graph_indices], q[self.graph_indices]
            with np.errstate(divide="ignore", invalid="ignore"):
                own = np.where(omega > 0, q / omega, own)
        return omega, q

    def _combine(self, own, xs, helds, f, sent=None) -> tuple[np.ndarray, ...]:
        """One W-MSR update of each x in `xs` from the edges' `helds`, the edges left out
        chosen on `sent` (default helds[0]) against `own`; their weight stays on the diagonal."""
        kept = kept_edges(self.graph_indptr, own, helds[0] if sent is None else sent, f)
        weight = np.where(kept, self.edge_weight, 0.0)
        self_weight = self.self_weight + row_sums(self.graph_indptr, self.edge_weight - weight)
        return tuple(self_weight * x + row_sums(self.graph_indptr, weight * held)
                     for x, held in zip(xs, helds, strict=True))  # fmt: skip


def _used_links(received: Reception, n: int, segments: np.ndarray | None) -> np.ndarray:
    """Mask of the received links usable by a symmetric design: the reverse link also arrived
    in the round (and both ends are on the same segment, when `segments` is given)."""
    m = len(received)
    # entry e of `heard` holds e + 1; its transpose's pattern marks the reversed links
    heard = sp.csr_matrix((np.arange(1.0, m + 1), received.src, _indptr(received.dst, n)), (n, n))
    reverse = heard.T.tocsr()
    reverse.data[:] = 1.0
    used = np.zeros(m, dtype=bool)
    used[heard.multiply(reverse).tocsr().data.astype(np.int64) - 1] = True
    if segments is not None:
        segments = np.asarray(segments)
        used &= segments[received.dst] == segments[received.src]
    return used


def _graph(received: Reception, used: np.ndarray, n: int) -> sp.csr_matrix:
    """Canonical symmetric adjacency of the used links (rows = receivers)."""
    dst = received.dst[used]
    return sp.csr_matrix((np.ones(len(dst)), received.src[used], _indptr(dst, n)), (n, n))


def _indptr(sorted_rows: np.ndarray, n: int) -> np.ndarray:
    """CSR row pointer of entries whose (ascending) row indices are `sorted_rows`."""
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(sorted_rows, minlength=n), out=indptr[1:])
    return indptr
