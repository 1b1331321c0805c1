"""Cooperation schemes (SPEC §7): how the fleet's estimates are combined over the beacon
rounds' graphs, as one component.

The estimator keeps, per vehicle, a local RLS bank ("theta_local", "P_local", never touched
here) and a cooperative bank on the same regressor ("theta_coop", "P_coop"), which this
component overwrites. Per beacon round the loop calls

    payload = cooperation.beacon(t, state)            # what each vehicle broadcasts
    links = radio.exchange(t, uids, positions, rng, payload=payload)
    result = cooperation.round(t, state, links, segments)

Schemes (`consensus.scheme`):

- ``paper`` — windows of 1/window_hz. A consensus state x ("theta_consensus") is iterated
  every round; at each window boundary (handled in `beacon`, before anything is sent) the
  cooperative estimate "theta_window" becomes the value x reached over the window, x restarts
  from the LSPI values (theta_coop) and LSPI restarts from the cooperative estimate with
  P = P0. The reported cooperative estimate is "theta_window".
- ``diffusion`` — adapt-then-combine every round, no resets: θ̂ ← W θ̂ (`plain`), or on the
  information pair Ω = 1/P, q = θ̂/P with θ̂ = q/Ω, P = 1/Ω (`information`), written back
  into the cooperative bank within the estimator's θ bounds and P clamps. The reported
  cooperative estimate is "theta_coop".

Every design is symmetric, so a link is used only if it delivered both ways in the round (and,
with ``link_filter = "same_segment"``, only between vehicles with equal segment ids): W(k) is
then doubly stochastic and, with fresh values (ideal radio, latency within the round), the
average of every connected component is preserved exactly. The first of the
`iterations_per_round` iterations uses the value each vehicle received from each neighbour
(stale when it was late); further iterations exchange over the same links without loss.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from coopest.config import ConsensusConfig, EstimatorConfig, NetworkConfig
from coopest.consensus.weights import row_sums, weight_matrix
from coopest.errors import BadInput
from coopest.network.graph import connected_components
from coopest.network.radio import Links, Reception

_WINDOW_EPS = 1e-6  # tolerance on t·window_hz when locating window boundaries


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


class Cooperation:
    """The cooperation scheme of `consensus` over the rounds of `network` (SPEC §7)."""

    def __init__(
        self,
        consensus: ConsensusConfig,
        estimator: EstimatorConfig,
        network: NetworkConfig,
        theta0: float,
    ):
        if consensus.weights == "constant" and consensus.alpha is None:
            raise BadInput("consensus.alpha: the constant weight design needs an edge weight α")
        if consensus.scheme == "paper" and consensus.window_hz > network.beacon_hz:
            raise BadInput(
                f"consensus.window_hz: an LSPI window needs at least one beacon round "
                f"(window_hz = {consensus.window_hz:g} > network.beacon_hz = "
                f"{network.beacon_hz:g})"
            )
        self.consensus = consensus
        self.estimator = estimator
        self.theta0 = float(theta0)
        self._window: int | None = None
        self._mixing: _Mixing | None = None

    @property
    def consensus_key(self) -> str:
        """The state column the consensus iterates."""
        return "theta_consensus" if self.consensus.scheme == "paper" else "theta_coop"

    def new_state(self, n: int) -> dict[str, np.ndarray]:
        """Extra per-vehicle columns of the scheme for n new vehicles (shape (n,))."""
        if self.consensus.scheme != "paper":
            return {}
        return {"theta_consensus": np.full(n, self.theta0), "theta_window": np.full(n, self.theta0)}

    def estimate(self, state: dict[str, np.ndarray]) -> np.ndarray:
        """The reported cooperative estimate θ̂ of every vehicle (contract column theta_coop)."""
        return state["theta_window" if self.consensus.scheme == "paper" else "theta_coop"]

    def beacon(self, t: float, state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Start the round at time t [s]: for `paper`, close the LSPI window when t reached its
        end; return the payload every vehicle broadcasts."""
        c = self.consensus
        if c.scheme == "paper":
            self._close_window(t, state)
            return {"theta": state["theta_consensus"].copy()}
        theta, p = state["theta_coop"], state["P_coop"]
        if c.weighting == "plain":
            return {"theta": theta.copy()}
        return {"omega": 1.0 / p, "q": theta / p}

    def round(
        self,
        t: float,
        state: dict[str, np.ndarray],
        links: Links,
        segments: np.ndarray | None = None,
    ) -> RoundResult:
        """Combine what arrived in the round (`links`, from the radio with this round's
        `beacon` payload) into the state; `segments` (n,) are the vehicles' integer road
        segment ids (needed by ``link_filter = "same_segment"``)."""
        c, est = self.consensus, self.estimator
        n = links.n
        if c.link_filter == "same_segment":
            if segments is None:
                raise ValueError("link_filter = same_segment needs the vehicles' segment ids")
        else:
            segments = None
        used = _used_links(links.received, n, segments)
        graph = _graph(links.received, used, n)
        mixing = self._mixing_for(graph)
        held = {k: v[used] for k, v in links.received.values.items()}
        iterations = c.iterations_per_round

        if c.scheme == "paper":
            x = state["theta_consensus"]
            x[...] = mixing.apply(x, held["theta"], iterations)
        elif c.weighting == "plain":
            theta = mixing.apply(state["theta_coop"], held["theta"], iterations)
            state["theta_coop"][...] = np.clip(theta, est.theta_min, est.theta_max)
        else:
            p = state["P_coop"]
            omega = mixing.apply(1.0 / p, held["omega"], iterations)
            q = mixing.apply(state["theta_coop"] / p, held["q"], iterations)
            omega = np.clip(omega, 1.0 / est.p_max, 1.0 / est.p_min)
            state["theta_coop"][...] = np.clip(q / omega, est.theta_min, est.theta_max)
            p[...] = 1.0 / omega

        count, labels = connected_components(graph)
        return RoundResult(
            t=float(t),
            links=links,
            weights=mixing.weights,
            degree=np.diff(graph.indptr),
            components=count,
            labels=labels,
            disagreement=disagreement(state[self.consensus_key], labels),
        )

    def _close_window(self, t: float, state: dict[str, np.ndarray]) -> None:
        """`paper`: at a window boundary, output x, restart x from LSPI, restart LSPI."""
        window = math.floor(t * self.consensus.window_hz + _WINDOW_EPS)
        if self._window is None:  # first round: the first window starts from the LSPI values
            state["theta_consensus"][...] = state["theta_coop"]
        elif window > self._window:
            est = self.estimator
            state["theta_window"][...] = np.clip(
                state["theta_consensus"], est.theta_min, est.theta_max
            )
            state["theta_consensus"][...] = state["theta_coop"]
            state["theta_coop"][...] = state["theta_window"]
            state["P_coop"][...] = est.p0
        self._window = window

    def _mixing_for(self, graph: sp.csr_matrix) -> _Mixing:
        """W(k) of the used graph; recomputed only when the graph changed (fixed graphs keep
        their W, which matters for the SDP of `fdla`)."""
        last = self._mixing
        if not (
            last is not None
            and last.weights.shape == graph.shape
            and np.array_equal(last.graph_indptr, graph.indptr)
            and np.array_equal(last.graph_indices, graph.indices)
        ):
            w = weight_matrix(graph, self.consensus.weights, self.consensus.alpha)
            self._mixing = last = _Mixing.of(w, graph)
        return last


def disagreement(x: np.ndarray, labels: np.ndarray) -> float:
    """max over components c of max_{i ∈ c} |x_i − mean_c(x)| (SPEC §10); 0 for no vehicle."""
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

    @staticmethod
    def of(w: sp.csr_matrix, graph: sp.csr_matrix) -> _Mixing:
        n = w.shape[0]
        rows = np.repeat(np.arange(n), np.diff(w.indptr))
        diag = w.indices == rows
        return _Mixing(
            weights=w,
            graph_indptr=graph.indptr.copy(),
            graph_indices=graph.indices.copy(),
            self_weight=w.data[diag],
            edge_weight=w.data[~diag],
        )

    def apply(self, x: np.ndarray, held: np.ndarray, iterations: int) -> np.ndarray:
        """`iterations` of x ← W x (paper eq. 3); the first uses held[e], the value the
        receiver of edge e holds from its sender, the others the current values."""
        y = self.self_weight * x + row_sums(self.graph_indptr, self.edge_weight * held)
        for _ in range(iterations - 1):
            y = self.weights @ y
        return y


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
