"""What runs on board every connected vehicle between two SUMO steps (model.md §2, §4, §5, §11).

:class:`Onboard` integrates, for the whole fleet at once, the wheel + LuGre plant on a chassis
that moves with the tyre force and is re-anchored to SUMO's speed every step, the sensors
(the speed from `sensors.speed_source`), the θ-free z filter and the local estimator
(:class:`OnboardState`, one row per vehicle): bias-compensated least squares in information
form over the block of one SUMO step, gated on the block's information, with a CUSUM change
detector and the standard deviation of θ̂ (coopest.estimation.rls). A cooperation scheme may
lend it one more estimator bank on the same regression (adapt-then-combine, model.md §7),
which the kernel updates with the same block and its own change detector.

The 1 kHz substep loop is one numba kernel over the state arrays; it compiles the very
numpy-style formulas that :mod:`coopest.physics` and :mod:`coopest.estimation` document and
test (``@jitable``). Its loops run over the vehicles inside the substeps, one loop per
stage (plant, sensors, estimator moments), each free of calls and branches, so LLVM
vectorises them; the estimator's update runs once per step. The noise of the step is drawn
beforehand from the run's Generator (physics.noise), in a fixed order, so a seed gives
bit-identical results.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from coopest.estimation import lspi, rls
from coopest.estimation.rls import RlsBank
from coopest.fleet import put_rows, take_rows
from coopest.physics import lugre, noise, numeric, sensors, wheel
from coopest.physics.sensors import SensorFaults

if TYPE_CHECKING:
    from coopest.config import Experiment

SUBSTEP_S = 1e-3  # h [s]
_REFERENCE_WHEEL, _INTEGRATED_ACCEL, _FUSED = (
    sensors.SPEED_SOURCES.index(name) for name in ("reference_wheel", "integrated_accel", "fused")
)


class OnboardState(NamedTuple):
    """Per-vehicle state on board, (n,) each; written only by :meth:`Onboard.advance`."""

    omega: np.ndarray  # wheel speed [rad/s]
    z: np.ndarray  # LuGre bristle deflection [m] (model.md §4)
    v_tyre: np.ndarray  # chassis speed the tyre sees at the end of the last step [m/s]
    zhat: np.ndarray  # the θ-free filter's ẑ [m] (model.md §5)
    v_hat: np.ndarray  # integrated-accelerometer or fused speed [m/s]
    f_filt: np.ndarray  # 1/(s+λ) filter state of f
    phi_filt: np.ndarray  # 1/(s+λ) filter state of φ
    theta_local: np.ndarray  # the local estimate θ̂ (the vehicle's own data only)
    p_local: np.ndarray  # its covariance P
    theta_prior_local: np.ndarray  # the prior it restarted from last, θ_p
    omega_prior_local: np.ndarray  # and that prior's weight ω_p
    theta_local_sd: np.ndarray  # sd(θ̂) of the local estimate (model.md §11)
    cusum_pos_local: np.ndarray  # CUSUM sums g⁺, g⁻ of the local estimate
    cusum_neg_local: np.ndarray
    alarms_local: np.ndarray  # int: change alarms of the local estimate so far
    theta_bank_sd: np.ndarray  # sd(θ̂) of the lent bank (NaN without one)
    cusum_pos_bank: np.ndarray  # CUSUM sums of the lent bank
    cusum_neg_bank: np.ndarray
    alarms_bank: np.ndarray  # int: change alarms of the lent bank so far
    scale_num: np.ndarray  # Σ weight·κ·min(ζ², 9) and Σ weight: the residual scale κ
    scale_den: np.ndarray
    excited: np.ndarray  # bool: the step's block was used (informative)
    step_a: np.ndarray  # the used block's I = Σ w·(φ² − d)/σ_f² (0 when it was not used)
    step_b: np.ndarray  # its J = Σ w·(φ·f − b)/σ_f²
    step_n: np.ndarray  # int: its number of samples
    step_alarm: np.ndarray  # bool: the local estimate's change detector alarmed in the step
    vr: np.ndarray  # true slip r·ω − v at the end of the last step [m/s]
    mu_tyre: np.ndarray  # true utilised friction F_x/F_n at the end of the last step
    mu_meas: np.ndarray  # measured friction a_meas/g at the end of the last step
    v_meas: np.ndarray  # measured speed at the end of the last step [m/s]

    @property
    def residual_scale(self) -> np.ndarray:
        """κ, the running ratio of the residuals to the nominal sensor noise (model.md §11)."""
        return self.scale_num / self.scale_den


def _make_kernel(fingerprint: str, square_root_stribeck: bool, adapts_bank: bool):
    @numba.njit(cache=True, error_model="numpy", fastmath={"contract", "arcp"})
    def advance_kernel(
        s, bank, faults, v0, accel, theta_true, pe, gnss_row, accel_noise, encoder_noise,
        speed_noise, gnss_noise, forgetting, h, tyre, whl, sen, lsp, est,
    ):  # fmt: skip
        assert fingerprint  # in the closure, hence in numba's cache key
        if square_root_stribeck:  # a compile-time constant
            tyre = lugre.with_square_root_stribeck(tyre)
        omega, z, v_tyre, zhat, v_hat = s.omega, s.z, s.v_tyre, s.zhat, s.v_hat
        f_filt, phi_filt, vr, mu, mu_meas, v_meas = (
            s.f_filt, s.phi_filt, s.vr, s.mu_tyre, s.mu_meas, s.v_meas,
        )  # fmt: skip
        speed_bias, speed_stuck = faults.speed_bias, faults.speed_stuck
        n = omega.size
        r = whl.radius
        rate = np.empty(n)
        slope = np.empty(n)
        v = np.empty(n)
        vr_meas = np.empty(n)
        r_omega_meas = np.empty(n)
        s_pp = np.zeros(n)
        s_pf = np.zeros(n)
        s_d = np.zeros(n)
        s_b = np.zeros(n)
        s_dd = np.zeros(n)
        for i in range(n):
            # the chassis re-anchors to SUMO; the slip and the speed filter's error carry over
            vr[i] = r * omega[i] - v_tyre[i]
            v[i] = v0[i]
            v_hat[i] += v0[i] - v_tyre[i]
            rate[i], slope[i] = lugre.relaxation(vr[i], vr[i] + v[i], theta_true[i], tyre)
        # Substep-outer, vehicle-inner, one loop per stage: each inner loop is free of calls
        # and branches (the noise is drawn beforehand) and touches few enough arrays for LLVM
        # to prove they do not overlap, so it is vectorised.
        for k in range(pe.size):
            # plant: demand from SUMO's speed, the chassis moves with the tyre force
            for i in range(n):
                v_sumo = wheel.chassis_speed(v0[i], accel[i], k * h)
                v_sumo_next = wheel.chassis_speed(v0[i], accel[i], (k + 1) * h)
                demand = numeric.where(v_sumo_next > 0.0, accel[i], (v_sumo_next - v_sumo) / h)
                v_pred = v[i] + h * wheel.GRAVITY * mu[i]
                v_pred = numeric.where(v_pred > 0.0, v_pred, 0.0)
                zi, vri = wheel.wheel_step(
                    z[i], vr[i], rate[i], slope[i], v_pred, demand, pe[k], h, tyre, whl
                )
                ci, dci = lugre.relaxation(vri, vri + v_pred, theta_true[i], tyre)
                z[i], vr[i], rate[i], slope[i] = zi, vri, ci, dci
                mui = tyre.sigma0 * zi + tyre.sigma1 * (vri - ci * zi) + tyre.sigma2 * vri
                mu[i] = mui
                v_next = v[i] + h * wheel.GRAVITY * mui
                v[i] = numeric.where(v_next > 0.0, v_next, 0.0)
            # sensors: every speed source, then the configured one (no branch)
            row_a = k if accel_noise.shape[0] > 1 else 0
            row_e = k if encoder_noise.shape[0] > 1 else 0
            row_v = k if speed_noise.shape[0] > 1 else 0
            fix = gnss_row[k] >= 0
            row_g = max(gnss_row[k], 0)
            integrated = sen.speed_source == _INTEGRATED_ACCEL
            fused = sen.speed_source == _FUSED
            for i in range(n):
                a_meas = sensors.accelerometer(mu[i], accel_noise[row_a, i], sen)
                omega_m = sensors.encoder((vr[i] + v[i]) / r, encoder_noise[row_e, i], sen)
                v_ref = sensors.reference_wheel_speed(v[i], speed_noise[row_v, i], sen)
                v_int = sensors.integrated_speed(v_hat[i], a_meas, h)
                v_fix = sensors.gnss_correction(v_int, v[i], gnss_noise[row_g, i], sen)
                v_int = numeric.where(fix, v_fix, v_int)
                v_fus = sensors.fused_speed(v_hat[i], a_meas, v_ref, h, sen)
                v_hat[i] = numeric.where(integrated, v_int, numeric.where(fused, v_fus, v_hat[i]))
                v_m = numeric.where(
                    sen.speed_source == _REFERENCE_WHEEL,
                    v_ref,
                    numeric.where(integrated | fused, v_hat[i], v[i]),
                )
                v_m = sensors.faulty_speed(v_m, speed_bias[i], speed_stuck[i])
                mu_meas[i] = a_meas / wheel.GRAVITY
                v_meas[i] = v_m
                r_omega_meas[i] = r * omega_m
                vr_meas[i] = r * omega_m - v_m
            # estimator: z filter, regression, optional 1/(s+λ), the block's moments
            for i in range(n):
                zh = lspi.zfilter_step(zhat[i], mu_meas[i], vr_meas[i], tyre, lsp)
                f, phi, sens = lspi.regression(
                    zh, mu_meas[i], vr_meas[i], r_omega_meas[i], tyre, lsp
                )
                ff = lspi.lowpass(f_filt[i], f, lsp)
                pf = lspi.lowpass(phi_filt[i], phi, lsp)
                zhat[i], f_filt[i], phi_filt[i] = zh, ff, pf
                m_pp, m_pf, m_d, m_b, m_dd = rls.sample_moments(ff, pf, sens, vr_meas[i], est)
                s_pp[i] += m_pp
                s_pf[i] += m_pf
                s_d[i] += m_d
                s_b[i] += m_b
                s_dd[i] += m_dd
        for i in range(n):
            v_tyre[i] = v[i]
            omega[i] = (vr[i] + v[i]) / r
        # the block of the step into the local estimate and the lent bank (model.md §11)
        for i in range(n):
            info, cross, used = rls.block_information(
                s_pp[i], s_pf[i], s_d[i], s_b[i], s_dd[i], est
            )
            scale = s.scale_num[i] / s.scale_den[i]
            th, pp, th_p, w_p, gp, gn, alarm, zeta_noise = rls.step(
                s.theta_local[i], s.p_local[i], s.theta_prior_local[i], s.omega_prior_local[i],
                s.cusum_pos_local[i], s.cusum_neg_local[i], info, cross, used, False, scale,
                forgetting, est,
            )  # fmt: skip
            s.scale_num[i], s.scale_den[i] = rls.residual_scale(
                s.scale_num[i], s.scale_den[i], zeta_noise, info, s.p_local[i], used
            )
            s.theta_local[i], s.p_local[i] = th, pp
            s.theta_prior_local[i], s.omega_prior_local[i] = th_p, w_p
            s.cusum_pos_local[i], s.cusum_neg_local[i] = gp, gn
            s.alarms_local[i] += numeric.where(alarm, 1, 0)
            scale = s.scale_num[i] / s.scale_den[i]
            s.theta_local_sd[i] = rls.theta_sd(th, pp, scale, est)
            s.excited[i] = used
            s.step_a[i] = numeric.where(used, info, 0.0)
            s.step_b[i] = numeric.where(used, cross, 0.0)
            s.step_n[i] = numeric.where(used, pe.size, 0)
            s.step_alarm[i] = alarm
            if adapts_bank:  # a compile-time constant; a change under the vehicle makes the
                # bank's data stale too
                th, pp, th_p, w_p, gp, gn, alarm, _ = rls.step(
                    bank.theta[i], bank.p[i], bank.theta_prior[i], bank.omega_prior[i],
                    s.cusum_pos_bank[i], s.cusum_neg_bank[i], info, cross, used, alarm, scale,
                    forgetting, est,
                )  # fmt: skip
                bank.theta[i], bank.p[i] = th, pp
                bank.theta_prior[i], bank.omega_prior[i] = th_p, w_p
                s.cusum_pos_bank[i], s.cusum_neg_bank[i] = gp, gn
                s.alarms_bank[i] += numeric.where(alarm, 1, 0)
                s.theta_bank_sd[i] = rls.theta_sd(th, pp, scale, est)

    return advance_kernel


_FINGERPRINT = numeric.source_fingerprint(numeric, lugre, wheel, sensors, lspi, rls)
_KERNELS = {
    (square_root, adapts): _make_kernel(_FINGERPRINT, square_root, adapts)
    for square_root in (True, False)
    for adapts in (True, False)
}


class Onboard:
    """Plant, sensors and local estimator of every connected vehicle (model.md §4–§5, §11)."""

    def __init__(self, exp: Experiment):
        step = exp.scenario.step_length_s
        if abs(step / SUBSTEP_S - round(step / SUBSTEP_S)) > 1e-9:
            raise ValueError(f"the step {step} s is not a multiple of the {SUBSTEP_S} s substep")
        h = SUBSTEP_S
        self.h = h
        self.tyre = lugre.TyreConstants.of(exp.tyre)
        self.wheel = wheel.with_chassis(
            wheel.WheelConstants.of(exp.wheel, exp.tyre, exp.road.brake_margin)
        )
        self.sensors = sensors.SensorConstants.of(exp.sensors, h)
        self.lspi = lspi.LspiConstants.of(exp.estimator, exp.tyre, h)
        slip = sensors.slip_noise(self.sensors, self.wheel.radius, h)
        self.estimator = rls.RlsConstants.of(
            exp.estimator, exp.tyre, self.lspi, slip, exp.sensors.accel_sigma
        )
        self._wheel_config = exp.wheel  # the PE torque's amplitudes and frequencies
        self._gnss_rate_hz = exp.sensors.gnss_rate_hz
        self._p0 = exp.estimator.p0
        self._faults = exp.sensors.faults
        reference = exp.sensors.speed_source in ("reference_wheel", "fused")
        self._speed_bias = exp.sensors.speed_bias if reference else 0.0
        self._buffers: dict[str, np.ndarray] = {}

    def new_rows(self, v0: np.ndarray, theta0: float | np.ndarray) -> OnboardState:
        """Rows for vehicles joining at speed `v0` [m/s] (one per vehicle): wheel rolling
        without slip, tyre and filters at rest, the local estimator at the prior (θ0, P0)
        without data, no alarm."""
        v0 = np.asarray(v0, dtype=float).reshape(-1)
        n = len(v0)
        zeros = np.zeros(n)
        theta0 = np.broadcast_to(np.asarray(theta0, dtype=float), (n,)).copy()
        p0 = np.full(n, self._p0)
        sd0 = rls.theta_sd(theta0, p0, 1.0, self.estimator)
        return OnboardState(
            omega=v0 / self.wheel.radius,
            z=zeros.copy(),
            v_tyre=v0.copy(),
            zhat=zeros.copy(),
            v_hat=v0.copy(),
            f_filt=zeros.copy(),
            phi_filt=zeros.copy(),
            theta_local=theta0,
            p_local=p0,
            theta_prior_local=theta0.copy(),
            omega_prior_local=1.0 / p0,
            theta_local_sd=sd0,
            cusum_pos_local=zeros.copy(),
            cusum_neg_local=zeros.copy(),
            alarms_local=np.zeros(n, dtype=np.int64),
            theta_bank_sd=np.full(n, np.nan),
            cusum_pos_bank=zeros.copy(),
            cusum_neg_bank=zeros.copy(),
            alarms_bank=np.zeros(n, dtype=np.int64),
            scale_num=np.full(n, rls.SCALE_PRIOR_BLOCKS),
            scale_den=np.full(n, rls.SCALE_PRIOR_BLOCKS),
            excited=np.zeros(n, dtype=bool),
            step_a=zeros.copy(),
            step_b=zeros.copy(),
            step_n=np.zeros(n, dtype=np.int64),
            step_alarm=np.zeros(n, dtype=bool),
            vr=zeros.copy(),
            mu_tyre=zeros.copy(),
            mu_meas=zeros.copy(),
            v_meas=v0.copy(),
        )

    def new_faults(self, vehicle_ids: Sequence[str], rng: np.random.Generator) -> SensorFaults:
        """The sensor faults of joining vehicles per `sensors.faults` (sensors.fault_rows)."""
        return sensors.fault_rows(vehicle_ids, self._faults, rng, self._speed_bias)

    def advance(
        self,
        state: OnboardState,
        faults: SensorFaults,
        v0: np.ndarray,
        a_sumo: np.ndarray,
        theta_true: np.ndarray,
        t0: float,
        dt: float,
        rng: np.random.Generator,
        bank: RlsBank | None = None,
        active: np.ndarray | None = None,
    ) -> None:
        """Integrate [t0, t0 + dt] in place: round(dt/h) substeps of h = 1 ms of plant,
        sensors and z filter, then the step's block into the local estimator (and into
        `bank` when given). `v0` [m/s] is SUMO's speed at t0, `a_sumo` [m/s²] its
        acceleration over the step, `theta_true` the road factor under each vehicle. Only the
        `active` rows (bool; default all) advance: a vehicle on no lane has no road under it,
        so its state is held."""
        if active is not None and not active.all():
            keep = np.flatnonzero(active)
            state_part = take_rows(state, keep)
            bank_part = None if bank is None else _take_bank(bank, keep)
            self.advance(
                state_part, take_rows(faults, keep), np.asarray(v0)[keep],
                np.asarray(a_sumo)[keep], np.asarray(theta_true)[keep], t0, dt, rng, bank_part,
            )  # fmt: skip
            put_rows(state, keep, state_part)
            if bank is not None:
                _put_bank(bank, keep, bank_part)
            return
        n_sub = round(dt / self.h)
        if n_sub < 1 or abs(n_sub * self.h - dt) > 1e-9:
            raise ValueError(f"dt = {dt} s is not a positive multiple of the {self.h} s substep")
        n = state.omega.size
        if n == 0:
            return
        sen = self.sensors
        pe = wheel.pe_torque(t0 + self.h * np.arange(1, n_sub + 1), self._wheel_config)
        integrated = sen.speed_source == _INTEGRATED_ACCEL
        fixes = sensors.gnss_fixes(t0, n_sub, self.h, self._gnss_rate_hz) & integrated
        gnss_row = np.where(fixes, np.cumsum(fixes) - 1, -1)
        # the noise of the step, drawn in a fixed order: accelerometer, encoder, speed, GNSS
        wheel_speed = sen.speed_source in (_REFERENCE_WHEEL, _FUSED)
        accel_noise = self._noise(rng, "accel", sen.accel_sigma, n_sub, n)
        encoder_noise = self._noise(rng, "encoder", sen.encoder_sigma, n_sub, n)
        speed_noise = self._noise(rng, "speed", sen.speed_sigma * wheel_speed, n_sub, n)
        gnss_noise = self._noise(rng, "gnss", sen.gnss_sigma, int(fixes.sum()), n)
        kernel = _KERNELS[self.tyre.stribeck_exponent == 0.5, bank is not None]
        lent = _whole_bank(bank) if bank is not None else _local_bank(state)
        forgetting = math.exp(-self.estimator.beta * dt)
        kernel(
            state, lent, faults,
            _as_float(v0, n), _as_float(a_sumo, n), _as_float(theta_true, n), pe, gnss_row,
            accel_noise, encoder_noise, speed_noise, gnss_noise, forgetting,
            self.h, self.tyre, self.wheel, self.sensors, self.lspi, self.estimator,
        )  # fmt: skip

    def _noise(
        self, rng: np.random.Generator, channel: str, sigma: float, rows: int, n: int
    ) -> np.ndarray:
        """Standard normal draws (rows, n) for a noise of standard deviation `sigma`, in a
        buffer kept between calls (megabytes allocated per step would cost more in page faults
        than the draws); one row of zeros, without drawing, when the noise is off."""
        if sigma <= 0.0 or rows == 0:
            return np.zeros((1, n))
        size = rows * n
        if self._buffers.get(channel, np.empty(0)).size < size:
            self._buffers[channel] = np.empty(size)
        out = self._buffers[channel][:size].reshape(rows, n)
        noise.fill_standard_normal(rng, out)
        return out


def _whole_bank(bank: RlsBank) -> RlsBank:
    """`bank` with its prior; a bank that keeps none gets a scratch one of weight 0 (its whole
    information counts as data, and a restart gives it P = P0)."""
    if bank.omega_prior is not None:
        return bank
    return bank._replace(theta_prior=bank.theta.copy(), omega_prior=np.zeros_like(bank.p))


def _local_bank(state: OnboardState) -> RlsBank:
    """A stand-in for the kernel's bank argument when no scheme lends one (never updated)."""
    return RlsBank(state.theta_local, state.p_local, state.theta_prior_local,
                   state.omega_prior_local)  # fmt: skip


def _take_bank(bank: RlsBank, keep: np.ndarray) -> RlsBank:
    return RlsBank(*(None if column is None else column[keep] for column in bank))


def _put_bank(bank: RlsBank, keep: np.ndarray, part: RlsBank) -> None:
    for column, values in zip(bank, part, strict=True):
        if column is not None:
            column[keep] = values


def _as_float(values, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), (n,)))
