"""Least squares in information form with bias compensation, information gating, change
detection and a calibrated standard deviation (model.md §5, §11), scalar θ per vehicle.

The samples (f_k, φ_k) of f = θ·φ (coopest.estimation.lspi) arrive every h; the estimator
works on the block of samples of one SUMO step. Per sample, with the weight w = 1/m²,
m² = 1 + α_n·φ² (w = 0 for |φ| ≤ φ_min), the sensitivity s = σ0·σ1·ẑ/g(vr) (φ = s·|vr|)
and the slip error ε of variance σ_ε² whose covariance with the noise of f is c_εf
(sensors.slip_noise):

    E[φ²]  = s²·(vr² + σ_ε²)                    →  d = ρ·s²·σ_ε²              errors in variables
    E[φ·f] = θ·E[φ·φ_true] + s·E[sgn vr_m]·c_εf  →  b = ρ·s·sgn(vr_m)·c_εf     (Stein's lemma)

(ρ = Σ h_j² of the optional 1/(s+λ) filter, 1 without it). Over a block, normalised by the
nominal variance σ_f² of f per sample:

    I = Σ w·(φ² − d)/σ_f²,   J = Σ w·(φ·f − b)/σ_f²          bias-compensated information
    used  ⇔  I ≥ I_min  and  Σ w·(φ² − d) > 3·√(2·Σ w²·d²)     information gate

(√(2·Σw²d²) is the standard deviation of Σ w·φ² when the block holds noise only). A bank keeps
its prior (θ_p, ω_p) apart from the information of its data (Ω, q) = (1/P − ω_p,
θ̂/P − ω_p·θ_p), so that what a vehicle shares is the information it gained from data. A used
block is added after forgetting, in time (ℓ = exp(−β·Δt)) and in information (memory M):

    ω_p ← λ·ω_p,   Ω ← λ·Ω + I,   q ← λ·q + J,    λ = ℓ·M/(M + I)   (never past P_max)
    θ̂ = clip((ω_p·θ_p + q)/(ω_p + Ω), θ1, θ2),    P = clamp(1/(ω_p + Ω), P_min, P_max)

so the memory holds the last ≈ M units of information, however long they took to collect;
an unused block changes nothing (a cruising vehicle keeps what it knows).

Change detection: the a-priori block score ψ = J − θ̂·I has the variance
V = κ·I·(1 + I·P) + (I·ε·θ̂)² (ε the relative model error); ζ = ψ/√V, limited to ±5, runs a
two-sided CUSUM on the used blocks,

    g⁺ ← max(0, g⁺ + ζ − k),   g⁻ ← max(0, g⁻ − ζ − k),   alarm ⇔ max(g⁺, g⁻) > H,

and an alarm restarts the bank from the prior (θ̂, P0) without data before the block is added.

Uncertainty: κ, the running residual variance relative to the nominal one, is the weighted
mean of ζ_n² = ψ²/(I·(1 + I·P)), each limited to 9·κ, over the last ≈ 100 used blocks
(weights 1/(1 + I·P), so that blocks dominated by the prior do not count; it starts at 1 with
the weight of 10 blocks). Model error biases θ̂ rather than the residuals, so it is not in κ
but in ε, and

    sd(θ̂) = √(P·κ + (ε·θ̂)²),     sd(μ̂) = μs·sd(θ̂)/θ̂².

The functions are numpy on scalars or arrays (the references the tests use) and ``@jitable``
ones are compiled into the on-board kernel.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from coopest.physics.numeric import clip, jitable, sqrt, where
from coopest.physics.wheel import GRAVITY

if TYPE_CHECKING:
    from coopest.config import EstimatorConfig, TyreConfig
    from coopest.estimation.lspi import LspiConstants

NOISE_FLOOR = 1e-10  # smallest nominal variance of f per sample (noise-free sensors) [-]
GATE_SIGMA = 3.0  # a block is used only if its information is 3 noise sd above zero
SCORE_CLIP = 5.0  # |ζ| enters the CUSUM at most this large (heavy-tailed residuals)
SCALE_CLIP = 9.0  # ζ² enters κ at most this large
SCALE_MEMORY = 0.99  # κ forgets by this per used block (≈ 100 blocks)
SCALE_PRIOR_BLOCKS = 10.0  # κ starts at 1 with the weight of this many blocks


class RlsBank(NamedTuple):
    """One estimator per vehicle, (n,) each: θ̂ [-], its covariance P [-], and the prior it
    started from, θ_p [-] with weight ω_p = ℓ^N/P0 [-] (None: not kept, so the whole
    information counts as data)."""

    theta: np.ndarray
    p: np.ndarray
    theta_prior: np.ndarray | None = None
    omega_prior: np.ndarray | None = None


class RlsConstants(NamedTuple):
    """Estimator constants (module doc)."""

    beta: float  # time forgetting rate β [1/s]
    memory: float  # M [-], information memory (0 = none)
    alpha_n: float  # α_n [-]
    phi_min: float  # samples with |φ| ≤ φ_min are left out [-]
    theta_min: float  # θ1
    theta_max: float  # θ2
    p0: float  # P0 [-], prior variance of θ̂
    p_min: float
    p_max: float
    noise_var: float  # σ_f² [-] per sample, ×(dc gain of the 1/(s+λ) filter)²
    slip_var: float  # ρ·σ_ε² [m²/s²] (0 = no compensation)
    slip_cov: float  # ρ·c_εf [m/s] (0 = no compensation)
    info_gate: float  # I_min [-]
    cusum_threshold: float  # H (inf = no change detection)
    cusum_drift: float  # k
    model_sd: float  # ε [-], relative model error

    @classmethod
    def of(
        cls,
        estimator: EstimatorConfig,
        tyre: TyreConfig,
        lspi: LspiConstants,
        slip: tuple[float, float],
        accel_sigma: float,
    ) -> RlsConstants:
        """`slip` = (σ_ε², c_εμ) of sensors.slip_noise, `accel_sigma` σ_a [m/s²]."""
        e = estimator
        variance, covariance = slip
        gain = tyre.sigma1 + tyre.sigma2  # f = … + (σ1 + σ2)·vr − μ_meas
        f_var = gain**2 * variance - 2.0 * gain * covariance + (accel_sigma / GRAVITY) ** 2
        compensate = 1.0 if e.bias_compensation else 0.0
        threshold = e.cusum_threshold
        if threshold <= 0.0:
            raise ValueError("the CUSUM threshold must be > 0")
        detect = e.change_detection == "cusum"
        return cls(
            beta=e.beta,
            memory=e.memory_info,
            alpha_n=e.alpha_n,
            phi_min=e.phi_min,
            theta_min=e.theta_min,
            theta_max=e.theta_max,
            p0=e.p0,
            p_min=e.p_min,
            p_max=e.p_max,
            noise_var=max(f_var, NOISE_FLOOR) * lspi.dc_gain**2,
            slip_var=compensate * lspi.white_gain * variance,
            slip_cov=compensate * lspi.white_gain * (gain * variance - covariance),
            info_gate=e.info_gate,
            cusum_threshold=threshold if detect else math.inf,
            cusum_drift=e.cusum_drift,
            model_sd=e.model_sd,
        )


@jitable
def sample_moments(f, phi, sensitivity, vr, k):
    """(w·φ², w·φ·f, w·d, w·b, w²·d²) of one sample (module doc); `sensitivity` is
    s = σ0·σ1·ẑ/g(vr) and `vr` the measured slip [m/s]."""
    w = where(np.abs(phi) > k.phi_min, 1.0 / (1.0 + k.alpha_n * phi * phi), 0.0)
    d = sensitivity * sensitivity * k.slip_var
    wd = w * d
    b = w * sensitivity * np.sign(vr) * k.slip_cov
    return w * phi * phi, w * phi * f, wd, b, wd * wd


@jitable
def block_information(s_pp, s_pf, s_d, s_b, s_dd, k):
    """(I, J, used) of a block from its sums of the sample moments (module doc)."""
    raw = s_pp - s_d
    info = raw / k.noise_var
    used = (info >= k.info_gate) & (raw > GATE_SIGMA * sqrt(2.0 * s_dd))
    return info, (s_pf - s_b) / k.noise_var, used


@jitable
def normalised_scores(cross, info, theta, p, scale, used, k):
    """(ζ, ζ_noise) on used blocks, 0 on the others: the a-priori score J − θ̂·I over
    √(κ·I·(1 + I·P) + (I·ε·θ̂)²) (the CUSUM's) and over √(I·(1 + I·P)) (the residual
    scale's: model error biases θ̂ rather than the residuals, so κ measures the noise)."""
    score = cross - theta * info
    noise = info * (1.0 + info * p)
    model = info * k.model_sd * theta
    zeta = score / sqrt(np.abs(scale * noise + model * model) + 1e-300)
    return where(used, zeta, 0.0), where(used, score / sqrt(np.abs(noise) + 1e-300), 0.0)


@jitable
def cusum(g_pos, g_neg, zeta, used, k):
    """One step of the two-sided CUSUM on ζ; returns (g⁺, g⁻, alarm). Unused blocks leave
    the sums as they are; after an alarm they restart at 0."""
    zeta = clip(zeta, -SCORE_CLIP, SCORE_CLIP)
    up = clip(g_pos + zeta - k.cusum_drift, 0.0, np.inf)
    down = clip(g_neg - zeta - k.cusum_drift, 0.0, np.inf)
    alarm = used & ((up > k.cusum_threshold) | (down > k.cusum_threshold))
    up = where(alarm, 0.0, where(used, up, g_pos))
    down = where(alarm, 0.0, where(used, down, g_neg))
    return up, down, alarm


@jitable
def update(theta, p, theta_prior, omega_prior, info, cross, used, alarm, forgetting, k):
    """One block into a bank: restart on `alarm`, forget and add (I, J) if `used`; returns
    (θ̂, P, θ_p, ω_p). `forgetting` is ℓ = exp(−β·Δt) of the block (module doc). The whole
    information 1/P stays within [1/P_max, 1/P_min]: forgetting stops at the first, and
    prior and data are scaled down together at the second."""
    total = 1.0 / p
    omega_prior = clip(omega_prior, 0.0, total)  # the prior never holds more than the whole
    omega = total - omega_prior
    q = theta * total - omega_prior * theta_prior
    theta_prior = where(alarm, theta, theta_prior)
    omega_prior = where(alarm, 1.0 / k.p0, omega_prior)
    omega = where(alarm, 0.0, omega)
    q = where(alarm, 0.0, q)
    gained = clip(info, 0.0, np.inf)
    kept = where(k.memory > 0.0, k.memory / (k.memory + gained + (k.memory == 0.0)), 1.0)
    floor = 1.0 / (k.p_max * (omega_prior + omega))  # P would pass P_max below this decay
    decay = clip(where(forgetting * kept > floor, forgetting * kept, floor), 0.0, 1.0)
    decay = where(used, decay, 1.0)
    omega_prior = decay * omega_prior
    omega = decay * omega + where(used, info, 0.0)
    q = decay * q + where(used, cross, 0.0)
    total = omega_prior + omega
    cap = 1.0 / (min(k.p_min, k.p0) * clip(total, 1e-300, np.inf))  # (the paper's P0 < P_min)
    cap = clip(cap, 0.0, 1.0)
    theta, p = estimate(theta_prior, cap * omega_prior, cap * omega, cap * q, k)
    return theta, p, theta_prior, cap * omega_prior


@jitable
def step(theta, p, theta_prior, omega_prior, g_pos, g_neg, info, cross, used, forced, scale,
         forgetting, k):  # fmt: skip
    """One block into a bank with its change detector: the normalised scores at the a-priori
    estimate, the CUSUM (an alarm also when `forced`), then :func:`update`. Returns
    (θ̂, P, θ_p, ω_p, g⁺, g⁻, alarm, ζ_noise)."""
    zeta, zeta_noise = normalised_scores(cross, info, theta, p, scale, used, k)
    g_pos, g_neg, alarm = cusum(g_pos, g_neg, zeta, used, k)
    alarm = alarm | forced
    theta, p, theta_prior, omega_prior = update(
        theta, p, theta_prior, omega_prior, info, cross, used, alarm, forgetting, k
    )
    return theta, p, theta_prior, omega_prior, g_pos, g_neg, alarm, zeta_noise


@jitable
def estimate(theta_prior, omega_prior, omega, q, k):
    """(θ̂, P) of a prior and the information of the data, θ̂ projected on [θ1, θ2] and P
    on [P_min, P_max] (P0 when that is below P_min: the paper's preset)."""
    total = clip(omega_prior + omega, 1.0 / k.p_max, np.inf)
    theta = clip((omega_prior * theta_prior + q) / total, k.theta_min, k.theta_max)
    return theta, clip(1.0 / total, min(k.p_min, k.p0), k.p_max)


@jitable
def residual_scale(num, den, zeta_noise, info, p, used):
    """The sums (Σ weight·min(ζ_noise², 9·κ), Σ weight) of κ after one block (module doc)."""
    weight = where(used, 1.0 / (1.0 + info * p), 0.0)
    decay = where(used, SCALE_MEMORY, 1.0)
    bound = SCALE_CLIP * num / den
    return decay * num + weight * min(zeta_noise * zeta_noise, bound), decay * den + weight


@jitable
def theta_sd(theta, p, scale, k):
    """sd(θ̂) = √(P·κ + (ε·θ̂)²) [-]."""
    model = k.model_sd * theta
    return sqrt(p * scale + model * model)


def mu_sd(theta, theta_sd, mu_s: float) -> np.ndarray:
    """sd(μ̂) = μs·sd(θ̂)/θ̂² for μ̂ = μs/θ̂ (first-order propagation)."""
    return mu_s * np.asarray(theta_sd) / np.asarray(theta) ** 2


def shared_information(bank: RlsBank) -> tuple[np.ndarray, np.ndarray]:
    """(Ω, q) = (1/P − ω_p, θ̂/P − ω_p·θ_p): the information a bank gained from data, which
    is what a vehicle shares; its prior stays with it (model.md §11). Combined information
    goes back through :func:`estimate` with the bank's own prior."""
    total = 1.0 / bank.p
    if bank.omega_prior is None:
        return total, bank.theta * total
    return total - bank.omega_prior, bank.theta * total - bank.omega_prior * bank.theta_prior
