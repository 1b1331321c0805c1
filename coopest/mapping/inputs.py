"""The map scheme's constants and what it reports (model.md §12); what it is given each step is
in coopest.consensus.inputs (OwnData, Places)."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from coopest.mapping.entries import FusionModel

if TYPE_CHECKING:
    from coopest.config import Experiment

EXCHANGES = ("v2v", "cloud", "both")
HEADER_BYTES = 16  # count u16, flags u16, sender u32, send time u32, check u32
ENTRY_BYTES = 40  # cell 8 (edge u32, bin u16, lane u8, claim u8), source u32, start u32 (ms),
#                   A, b, κ float32, n u32, first, last u32 (ms)


class MapConstants(NamedTuple):
    """The map's settings (`[map]`, model.md §12) and the few others it needs."""

    cell_length_m: float = 50.0  # cell length along the lane [m]
    by_lane: bool = True  # a cell per lane (else the lanes of an edge merged)
    half_life_s: float = 600.0  # decay of an entry's weight, 2^(−age/half-life) [s]
    min_information: float = 1.0  # information A a kept entry and a known cell need at least
    max_age_s: float = 1800.0  # entries older than this (since their last sample) are dropped [s]
    max_entries: int = 20000  # entries one vehicle keeps at most (the oldest go first)
    preview_m: float = 1000.0  # how far ahead along its route a vehicle looks [m]
    entries_per_beacon: int = 24  # entries one beacon carries at most
    forward_window_s: float = 2.0  # an entry is forwarded only within this time of its arrival [s]
    hazard_mu: float = 0.5  # entries with μ̂ ≤ this are carried: forwarded again every carry period
    carry_period_s: float = 1.0  # [s]
    exchange: str = "v2v"  # "v2v" | "cloud" | "both"
    cloud_upload_s: float = 30.0  # each vehicle uploads its finished entries this often [s]
    cloud_latency_s: float = 30.0  # an upload reaches the cloud's map this much later [s]
    cloud_download_s: float = 60.0  # each vehicle downloads the cells ahead this often [s]
    mu_s: float = 0.9  # tyre μs: θ = μs/μ_max (model.md §4)
    theta0: float = 1.0  # prior θ0 of a joining vehicle (model.md §5)
    theta_min: float = 0.8  # the estimator's projection bounds [θ1, θ2]; a fused θ̂ is clipped
    theta_max: float = 20.0
    message_max_age_s: float = 0.3  # network.max_age_s: how long a beacon may be in flight [s]
    model_sd: float = 0.02  # ε: the estimator's relative model error (§11), in each entry
    change_z: float = 4.0  # own data this many sd from the map's cell: trusted, and a claim
    trim_sources: int = 0  # F: per cell the F sources farthest from the median are left out

    @classmethod
    def of(cls, exp: Experiment) -> MapConstants:
        m = exp.map
        return cls(
            cell_length_m=float(m.cell_length_m),
            by_lane=bool(m.by_lane),
            half_life_s=float(m.half_life_s),
            min_information=float(m.min_information),
            max_age_s=float(m.max_age_s),
            max_entries=int(m.max_entries),
            preview_m=float(m.preview_m),
            entries_per_beacon=int(m.entries_per_beacon),
            forward_window_s=float(m.forward_window_s),
            hazard_mu=float(m.hazard_mu),
            carry_period_s=float(m.carry_period_s),
            exchange=str(m.exchange),
            cloud_upload_s=float(m.cloud_upload_s),
            cloud_latency_s=float(m.cloud_latency_s),
            cloud_download_s=float(m.cloud_download_s),
            mu_s=float(exp.tyre.mu_s),
            theta0=float(exp.theta0),
            theta_min=float(exp.estimator.theta_min),
            theta_max=float(exp.estimator.theta_max),
            message_max_age_s=float(exp.network.max_age_s),
            model_sd=float(exp.estimator.model_sd),
            change_z=float(m.change_z),
            trim_sources=int(m.trim_sources),
        ).checked()

    def checked(self) -> MapConstants:
        """These constants, or ValueError naming the first one the map cannot work with."""
        positive = (
            "cell_length_m", "half_life_s", "min_information", "max_age_s", "forward_window_s",
            "hazard_mu", "carry_period_s", "cloud_upload_s", "cloud_download_s", "mu_s",
            "theta_min", "change_z",
        )  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"map: {name} = {getattr(self, name)} must be > 0")
        for name in ("preview_m", "cloud_latency_s", "message_max_age_s", "model_sd"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"map: {name} = {getattr(self, name)} must be ≥ 0")
        if self.trim_sources < 0:
            raise ValueError(f"map: trim_sources = {self.trim_sources} must be ≥ 0")
        for name in ("entries_per_beacon", "max_entries"):
            if getattr(self, name) < 1:
                raise ValueError(f"map: {name} = {getattr(self, name)} must be ≥ 1")
        if self.exchange not in EXCHANGES:
            raise ValueError(f"map: exchange {self.exchange!r} is not one of {EXCHANGES}")
        if not self.theta_min <= self.theta0 <= self.theta_max:
            raise ValueError("map: θ0 must lie within [theta_min, theta_max]")
        return self

    @property
    def model(self) -> FusionModel:
        """What fusing entries needs (coopest.mapping.entries)."""
        return FusionModel(
            self.half_life_s, self.model_sd, self.theta_min, self.theta_max, self.trim_sources
        )

    @property
    def v2v(self) -> bool:
        return self.exchange in ("v2v", "both")

    @property
    def cloud(self) -> bool:
        return self.exchange in ("cloud", "both")


class Knowledge(NamedTuple):
    """What each vehicle knows after the step (one element per fleet row)."""

    theta: np.ndarray  # θ̂_coop: the fused θ̂ of its current cell where known, else θ̂_local
    theta_sd: np.ndarray  # its standard deviation
    mu: np.ndarray  # mu_coop = μs/θ̂_coop
    mu_sd: np.ndarray  # sd(mu_coop) = μs·sd(θ̂)/θ̂²
    known: np.ndarray  # bool: its current cell is known
    mu_ahead: np.ndarray  # the lowest fused μ̂ of a known cell on its route within preview_m
    ahead_m: np.ndarray  # [m] distance to the start of that cell (NaN: nothing ahead known)
