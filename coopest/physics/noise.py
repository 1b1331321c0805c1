"""Standard normal draws for the 1 kHz sensor noise: Box–Muller on the generator's uniforms.

Each uniform double u = k·2⁻⁵³ of ``rng.random`` carries 53 random bits k; its top 27 bits
give v = (hi + ½)/2²⁷ ∈ (0, 1), its low 26 bits an angle φ = 2π·lo/2²⁶, hence two
independent N(0, 1) deviates √(−2·ln v)·(cos φ, sin φ) (Box & Muller 1958): exactly normal
up to the resolution of v and φ (the tails stop at 6.2σ, probability 5e-10). The log, sin
and cos are polynomials (relative error ~1e-15), so the loop vectorises.

Why not ``rng.standard_normal``: the on-board model draws two deviates per vehicle and
millisecond, 2·10⁵ per 0.1 s for 1000 vehicles; numpy's ziggurat costs ≈ 10 ns a draw on
this machine and numba's ≈ 5 ns, this ≈ 2.5 ns, which decides whether the on-board time
budget is met. The caller keeps the buffers: allocating megabytes per SUMO step costs more in
page faults than the draws.
"""

import math

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic, register_jitable

from coopest.physics.numeric import sqrt


def fill_standard_normal(rng: np.random.Generator, out: np.ndarray, uniform: np.ndarray) -> None:
    """Fill the contiguous float64 array `out` with independent N(0, 1) draws, consuming
    ⌈out.size/2⌉ uniforms of `rng` (written to the scratch array `uniform`, at least that
    long)."""
    flat = out.reshape(-1)
    pairs = (flat.size + 1) // 2
    rng.random(out=uniform[:pairs])
    _box_muller(uniform[:pairs], flat)


@intrinsic
def _float_bits(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _bits_float(typingctx, bits):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_MANTISSA = (1 << 52) - 1
_ONE_BITS = 1023 << 52  # the exponent field of 1.0
_LN2 = math.log(2.0)
_SQRT2 = math.sqrt(2.0)


@register_jitable(inline="always")
def _log(x):
    """ln x for normal x > 0: x = 2^e·m, m ∈ [√½, √2), ln m = 2·atanh((m − 1)/(m + 1))."""
    bits = _float_bits(x)
    e = (bits >> 52) - 1023
    m = _bits_float((bits & _MANTISSA) | _ONE_BITS)
    big = m > _SQRT2
    m = m * 0.5 if big else m
    e = e + 1 if big else e
    s = (m - 1.0) / (m + 1.0)  # |s| ≤ 0.172: the series to s^21 is exact to 1e-17
    s2 = s * s
    p = 1.0 / 21.0
    for k in range(19, 0, -2):
        p = p * s2 + 1.0 / k
    return e * _LN2 + 2.0 * s * p


@register_jitable(inline="always")
def _cos_sin(a):
    """(cos a, sin a) for a ∈ [0, π/2): Taylor series to a^21 (error below 1e-16)."""
    a2 = a * a
    c = 1.0
    s = 1.0
    for k in range(20, 0, -2):  # Horner from the a^20 (cos) and a^21 (sin) terms
        c = 1.0 - c * a2 * (1.0 / (k * (k - 1)))
        s = 1.0 - s * a2 * (1.0 / ((k + 1) * k))
    return c, a * s


@register_jitable(inline="always")
def _normal_pair(u):
    """The two N(0, 1) deviates of one uniform u = k·2⁻⁵³ (module doc)."""
    bits = np.int64(u * 2.0**53)  # exact
    v = (float(bits >> 26) + 0.5) * 2.0**-27
    radius = sqrt(-2.0 * _log(v))
    c, s = _cos_sin(float(bits & 0xFFFFFF) * (2.0**-24 * 0.5 * math.pi))
    # rotate by the quadrant (bits 24 and 25): by π/2 if bit 24, then by π if bit 25
    odd = (bits & (1 << 24)) != 0
    x = -s if odd else c
    y = c if odd else s
    radius = -radius if (bits & (1 << 25)) != 0 else radius
    return radius * x, radius * y


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _box_muller(uniform, out):
    for j in range(out.size // 2):
        out[2 * j], out[2 * j + 1] = _normal_pair(uniform[j])
    if out.size % 2:
        out[-1] = _normal_pair(uniform[-1])[0]
