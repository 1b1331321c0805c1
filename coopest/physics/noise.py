"""Standard normal draws for the 1 kHz sensor noise, vectorised.

The draws of one call come from SplitMix64 (Steele, Lea & Flood 2014: a Weyl sequence
key + j·γ through a 64-bit mixing function; it passes BigCrush) keyed by one 64-bit draw of
the run's generator, so a seed still fixes everything, and every word can be computed
independently. Each word gives two 32-bit uniforms, v = (hi + ½)/2³² ∈ (0, 1) and an angle
φ = 2π·lo/2³², hence two independent N(0, 1) deviates √(−2·ln v)·(cos φ, sin φ) (Box &
Muller 1958): normal up to the 32-bit resolution of v and φ (the tails stop at 6.7σ,
probability 2e-11) and the accuracy of the sin and cos polynomials (1e-10).

Why not ``rng.standard_normal``: the on-board model draws two deviates per vehicle and
millisecond, 2·10⁵ per 0.1 s for 1000 vehicles. numpy's ziggurat costs ≈ 10 ns a draw on
this machine, numba's ≈ 5 ns and even numpy's raw 64-bit words ≈ 2.5 ns; this loop has no
calls and no branches, LLVM vectorises it, and it costs ≈ 1 ns, which decides whether the
on-board time budget is met.
"""

import math

import numba
import numpy as np

from coopest.physics import numeric
from coopest.physics.numeric import jitable, log, sqrt, where

_GAMMA = np.uint64(0x9E3779B97F4A7C15)  # SplitMix64 increment (2^64 / golden ratio)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S27, _S30, _S31, _S32 = (np.uint64(k) for k in (27, 30, 31, 32))
_LOW32 = np.uint64(0xFFFFFFFF)


def fill_standard_normal(rng: np.random.Generator, out: np.ndarray) -> None:
    """Fill the contiguous float64 array `out` with independent N(0, 1) draws; consumes one
    64-bit draw of `rng`."""
    key = rng.integers(0, 2**64, dtype=np.uint64)
    _box_muller(key, out.reshape(-1))


@jitable
def _splitmix64(key, j):
    """Word j of the SplitMix64 stream seeded with `key` (uint64 arithmetic wraps)."""
    z = key + (j + np.uint64(1)) * _GAMMA
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@jitable
def _cos_sin(a):
    """(cos a, sin a) for a ∈ [0, π/2): Taylor series to a^14 and a^15 (error below 1e-9)."""
    a2 = a * a
    c = 1.0
    s = 1.0
    for k in range(14, 0, -2):  # Horner from the a^14 (cos) and a^15 (sin) terms
        c = 1.0 - c * a2 * (1.0 / (k * (k - 1)))
        s = 1.0 - s * a2 * (1.0 / ((k + 1) * k))
    return c, a * s


@jitable
def _normal_pair(word):
    """The two N(0, 1) deviates of one random 64-bit word (module doc)."""
    hi = np.int64(word >> _S32)
    lo = np.int64(word & _LOW32)
    v = (float(hi) + 0.5) * 2.0**-32
    radius = sqrt(-2.0 * log(v))
    c, s = _cos_sin(float(lo & 0x3FFFFFFF) * (2.0**-30 * 0.5 * math.pi))
    # rotate by the quadrant (bits 30 and 31 of lo): by π/2 if bit 30, then by π if bit 31
    odd = (lo & (1 << 30)) != 0
    x = where(odd, -s, c)
    y = where(odd, c, s)
    radius = where((lo & (1 << 31)) != 0, -radius, radius)
    return radius * x, radius * y


def _make_box_muller(fingerprint: str):
    @numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
    def box_muller(key, out):
        assert fingerprint  # in the closure, hence in numba's cache key
        for j in range(out.size // 2):
            out[2 * j], out[2 * j + 1] = _normal_pair(_splitmix64(key, np.uint64(j)))
        if out.size % 2:
            out[-1] = _normal_pair(_splitmix64(key, np.uint64(out.size // 2)))[0]

    return box_muller


_box_muller = _make_box_muller(numeric.source_fingerprint(numeric))
