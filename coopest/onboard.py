"""What runs on board every connected vehicle between two SUMO steps (SPEC §2, §4, §5).

:class:`Onboard` integrates, for the whole fleet at once, the wheel + LuGre plant driven by
SUMO's speed and acceleration, the sensors, the θ-free z filter and two RLS banks on the same
regressor: ``theta_local``/``P_local``, which only ever sees the vehicle's own data, and
``theta_coop``/``P_coop``, which the cooperation layer overwrites between calls. Per-vehicle
state is a dict of 1-D arrays (one row per vehicle) that the fleet table stores, concatenates
and compacts.

The 1 kHz substep loop is one numba kernel over the state arrays; it compiles the very
numpy-style formulas that :mod:`coopest.physics` and :mod:`coopest.estimation` document and
test (``@jitable``). Its loops run over the vehicles inside the substeps, one loop per
stage (plant, sensors, estimator), each free of calls and branches, so LLVM vectorises them;
the noise of the step is drawn beforehand from the run's Generator (physics.noise), in a
fixed order, so a seed gives bit-identical results.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from coopest.config import Experiment
from coopest.errors import BadInput
from coopest.estimation import lspi, rls
from coopest.physics import lugre, noise, numeric, sensors, wheel

SUBSTEP_S = 1e-3  # h [s]
_REFERENCE_WHEEL, _INTEGRATED_ACCEL = (
    sensors.SPEED_SOURCES.index(name) for name in ("reference_wheel", "integrated_accel")
)


def _make_kernel(fingerprint: str, square_root_stribeck: bool):
    @numba.njit(cache=True, error_model="numpy", fastmath={"contract", "arcp"})
    def advance_kernel(
        omega, z, zhat, v_hat, f_filt, phi_filt, theta_local, p_local, theta_coop, p_coop,
        speed_bias, speed_stuck, excited, vr, mu, mu_meas, v_meas,
        v0, accel, theta_true, pe, gnss_row, accel_noise, encoder_noise, speed_noise,
        gnss_noise, h, tyre, whl, sen, lsp, gains,
    ):  # fmt: skip
        assert fingerprint  # in the closure, hence in numba's cache key
        if square_root_stribeck:  # a compile-time constant
            tyre = lugre.with_square_root_stribeck(tyre)
        n = omega.size
        r = whl.radius
        rate = np.empty(n)
        slope = np.empty(n)
        vr_meas = np.empty(n)
        r_omega_meas = np.empty(n)
        for i in range(n):
            vr[i] = r * omega[i] - v0[i]
            rate[i], slope[i] = lugre.relaxation(vr[i], r * omega[i], theta_true[i], tyre)
            excited[i] = False
        # Substep-outer, vehicle-inner, one loop per stage: each inner loop is free of calls
        # and branches (the noise is drawn beforehand) and touches few enough arrays for LLVM
        # to prove they do not overlap, so it is vectorised.
        for k in range(pe.size):
            # plant: SUMO's chassis speed, wheel + tyre
            for i in range(n):
                v = wheel.chassis_speed(v0[i], accel[i], k * h)
                v_next = wheel.chassis_speed(v0[i], accel[i], (k + 1) * h)
                a_step = numeric.where(v_next > 0.0, accel[i], (v_next - v) / h)
                zi, vri = wheel.wheel_step(
                    z[i], vr[i], rate[i], slope[i], v_next, a_step, pe[k], h, tyre, whl
                )
                ci, dci = lugre.relaxation(vri, vri + v_next, theta_true[i], tyre)
                z[i], vr[i], rate[i], slope[i] = zi, vri, ci, dci
                mu[i] = tyre.sigma0 * zi + tyre.sigma1 * (vri - ci * zi) + tyre.sigma2 * vri
            # sensors: every speed source, then the configured one (no branch)
            row_a = k if accel_noise.shape[0] > 1 else 0
            row_e = k if encoder_noise.shape[0] > 1 else 0
            row_v = k if speed_noise.shape[0] > 1 else 0
            fix = gnss_row[k] >= 0
            row_g = max(gnss_row[k], 0)
            for i in range(n):
                v_next = wheel.chassis_speed(v0[i], accel[i], (k + 1) * h)
                a_meas = sensors.accelerometer(mu[i], accel_noise[row_a, i], sen)
                omega_m = sensors.encoder((vr[i] + v_next) / r, encoder_noise[row_e, i], sen)
                v_ref = sensors.reference_wheel_speed(v_next, speed_noise[row_v, i], sen)
                v_int = sensors.integrated_speed(v_hat[i], a_meas, h)
                v_fix = sensors.gnss_correction(v_int, v_next, gnss_noise[row_g, i], sen)
                v_int = numeric.where(fix, v_fix, v_int)
                integrated = sen.speed_source == _INTEGRATED_ACCEL
                v_hat[i] = numeric.where(integrated, v_int, v_hat[i])
                v_m = numeric.where(
                    sen.speed_source == _REFERENCE_WHEEL,
                    v_ref,
                    numeric.where(integrated, v_int, v_next),
                )
                v_m = sensors.faulty_speed(v_m, speed_bias[i], speed_stuck[i])
                mu_meas[i] = a_meas / wheel.GRAVITY
                v_meas[i] = v_m
                r_omega_meas[i] = r * omega_m
                vr_meas[i] = r * omega_m - v_m
            # estimator: z filter, regression, optional 1/(s+λ), both RLS banks
            for i in range(n):
                zh = lspi.zfilter_step(zhat[i], mu_meas[i], vr_meas[i], tyre, lsp)
                f, phi = lspi.regression(zh, mu_meas[i], vr_meas[i], r_omega_meas[i], tyre, lsp)
                ff = lspi.lowpass(f_filt[i], f, lsp)
                pf = lspi.lowpass(phi_filt[i], phi, lsp)
                zhat[i], f_filt[i], phi_filt[i] = zh, ff, pf
                theta_local[i], p_local[i], updated = rls.rls_step(
                    theta_local[i], p_local[i], ff, pf, gains
                )
                theta_coop[i], p_coop[i], _ = rls.rls_step(theta_coop[i], p_coop[i], ff, pf, gains)
                excited[i] |= updated
        for i in range(n):
            omega[i] = (vr[i] + wheel.chassis_speed(v0[i], accel[i], pe.size * h)) / r

    return advance_kernel


_FINGERPRINT = numeric.source_fingerprint(numeric, lugre, wheel, sensors, lspi, rls)
_KERNELS = {square_root: _make_kernel(_FINGERPRINT, square_root) for square_root in (True, False)}


class Onboard:
    """Plant, sensors and local estimator of every connected vehicle (SPEC §4–§5).

    State columns (all shape (n,)):

    - plant: ``omega`` [rad/s], ``z`` [m] (LuGre bristle state);
    - estimator: ``zhat`` [m], ``v_hat`` [m/s] (integrated-accelerometer speed),
      ``f_filt``, ``phi_filt`` (1/(s+λ) filter states), ``theta_local``, ``P_local``,
      ``theta_coop``, ``P_coop``;
    - sensor faults: ``speed_bias`` [m/s], ``speed_stuck`` [m/s] (NaN = not stuck),
      ``lying_theta`` (NaN = honest; read by the cooperation layer);
    - diagnostics of the last step: ``excited`` (bool: an RLS update happened), ``vr`` [m/s]
      true slip, ``mu_tyre`` true utilised friction, ``mu_meas``, ``v_meas`` [m/s] at the end
      of the step.
    """

    def __init__(self, exp: Experiment):
        step = exp.scenario.step_length_s
        if abs(step / SUBSTEP_S - round(step / SUBSTEP_S)) > 1e-9:
            raise BadInput(
                f"scenario.step_length_s: {step} is not a multiple of the {SUBSTEP_S} s substep"
            )
        h = SUBSTEP_S
        self.h = h
        self.exp = exp
        self.tyre = lugre.TyreConstants.of(exp.tyre)
        self.wheel = wheel.WheelConstants.of(exp.wheel, exp.tyre, exp.road.brake_margin)
        self.sensors = sensors.SensorConstants.of(exp.sensors)
        self.lspi = lspi.LspiConstants.of(exp.estimator, exp.tyre, h)
        self.gains = rls.RlsGains.of(exp.estimator, h)
        reference = exp.sensors.speed_source == "reference_wheel"
        self._speed_bias = exp.sensors.speed_bias if reference else 0.0
        self._buffers: dict[str, np.ndarray] = {}

    def new_state(
        self, n: int, v0: np.ndarray, theta_true: np.ndarray, theta0: float | np.ndarray
    ) -> dict[str, np.ndarray]:
        """Rows for `n` new vehicles at speed `v0` [m/s]: wheel rolling without slip, tyre
        and filters at rest, both RLS banks at the prior (θ0, P0), no fault.

        `theta_true` is accepted for symmetry with :meth:`advance` (the tyre starts unloaded,
        whatever the road).
        """
        v0 = np.broadcast_to(np.asarray(v0, dtype=float), (n,))
        np.broadcast_to(np.asarray(theta_true, dtype=float), (n,))  # shape check
        theta0 = np.broadcast_to(np.asarray(theta0, dtype=float), (n,))
        p0 = np.full(n, self.exp.estimator.p0)
        zeros = np.zeros(n)
        return {
            "omega": v0 / self.wheel.radius,
            "z": zeros.copy(),
            "zhat": zeros.copy(),
            "v_hat": v0.copy(),
            "f_filt": zeros.copy(),
            "phi_filt": zeros.copy(),
            "theta_local": theta0.copy(),
            "P_local": p0,
            "theta_coop": theta0.copy(),
            "P_coop": p0.copy(),
            "speed_bias": np.full(n, self._speed_bias),
            "speed_stuck": np.full(n, np.nan),
            "lying_theta": np.full(n, np.nan),
            "excited": np.zeros(n, dtype=bool),
            "vr": zeros.copy(),
            "mu_tyre": zeros.copy(),
            "mu_meas": zeros.copy(),
            "v_meas": v0.copy(),
        }

    def assign_faults(
        self, state: dict[str, np.ndarray], vehicle_ids: Sequence[str], rng: np.random.Generator
    ) -> None:
        """Mark the faulty vehicles among new rows (`state` from :meth:`new_state`, one id per
        row) per `sensors.faults`, in place (sensors.fault_columns)."""
        columns = sensors.fault_columns(vehicle_ids, self.exp.sensors.faults, rng)
        state["speed_bias"] += columns["speed_bias"]
        state["speed_stuck"][:] = columns["speed_stuck"]
        state["lying_theta"][:] = columns["lying_theta"]

    def advance(
        self,
        state: dict[str, np.ndarray],
        v0: np.ndarray,
        a_sumo: np.ndarray,
        theta_true: np.ndarray,
        t0: float,
        dt: float,
        rng: np.random.Generator,
    ) -> None:
        """Integrate [t0, t0 + dt] in place: round(dt/h) substeps of h = 1 ms of plant,
        sensors, z filter and both RLS banks. `v0` [m/s] is SUMO's speed at t0, `a_sumo`
        [m/s²] its acceleration over the step, `theta_true` the road factor under each
        vehicle."""
        n_sub = round(dt / self.h)
        if n_sub < 1 or abs(n_sub * self.h - dt) > 1e-9:
            raise ValueError(f"dt = {dt} s is not a positive multiple of the {self.h} s substep")
        n = state["omega"].size
        if n == 0:
            return
        sen = self.sensors
        pe = wheel.pe_torque(t0 + self.h * np.arange(1, n_sub + 1), self.exp.wheel)
        integrated = sen.speed_source == _INTEGRATED_ACCEL
        fixes = sensors.gnss_fixes(t0, n_sub, self.h, self.exp.sensors.gnss_rate_hz) & integrated
        gnss_row = np.where(fixes, np.cumsum(fixes) - 1, -1)
        # the noise of the step, drawn in a fixed order: accelerometer, encoder, speed, GNSS
        reference = sen.speed_source == _REFERENCE_WHEEL
        accel_noise = self._noise(rng, "accel", sen.accel_sigma, n_sub, n)
        encoder_noise = self._noise(rng, "encoder", sen.encoder_sigma, n_sub, n)
        speed_noise = self._noise(rng, "speed", sen.speed_sigma * reference, n_sub, n)
        gnss_noise = self._noise(rng, "gnss", sen.gnss_sigma, int(fixes.sum()), n)
        s = state
        _KERNELS[self.tyre.stribeck_exponent == 0.5](
            s["omega"], s["z"], s["zhat"], s["v_hat"], s["f_filt"], s["phi_filt"],
            s["theta_local"], s["P_local"], s["theta_coop"], s["P_coop"],
            s["speed_bias"], s["speed_stuck"], s["excited"],
            s["vr"], s["mu_tyre"], s["mu_meas"], s["v_meas"],
            _as_float(v0, n), _as_float(a_sumo, n), _as_float(theta_true, n), pe, gnss_row,
            accel_noise, encoder_noise, speed_noise, gnss_noise,
            self.h, self.tyre, self.wheel, self.sensors, self.lspi, self.gains,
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


def _as_float(values, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), (n,)))
