"""The compiled twins of the numpy helpers, and the vectorised Gaussian noise."""

import math
import types

import numba
import numpy as np
import pytest
from scipy import stats

from coopest.physics import noise, numeric


@numba.njit(error_model="numpy")  # as in the kernels
def compiled(x, a, lo, hi):
    out = np.empty((6, x.size))
    for i in range(x.size):
        out[0, i] = numeric.sqrt(x[i])
        out[1, i] = numeric.log(x[i])
        out[2, i] = numeric.exp_neg(min(x[i], 60.0))
        out[3, i] = numeric.power(x[i], a)
        out[4, i] = numeric.clip(x[i], lo, hi)
        out[5, i] = numeric.where(x[i] > 1.0, x[i], -x[i])
    return out


@pytest.mark.parametrize("a", [0.5, 0.8, 2.3])
def test_compiled_helpers_agree_with_numpy(a):
    x = np.concatenate(
        [10 ** np.random.default_rng(0).uniform(-300, 300, 5000), np.linspace(1e-6, 60, 5000)]
    )
    out = compiled(x, a, 0.5, 20.0)
    np.testing.assert_allclose(out[0], np.sqrt(x), rtol=1e-15)
    np.testing.assert_allclose(out[1], np.log(x), rtol=1e-15, atol=1e-15)
    small = x <= 20
    np.testing.assert_allclose(out[2][small], np.exp(-x[small]), rtol=2e-14)
    np.testing.assert_allclose(out[2][~small], np.exp(-np.minimum(x[~small], 60)), rtol=1e-9)
    assert numeric.power(0.0, a) == 0.0 and 0 < compiled(np.zeros(1), a, 0, 1)[3, 0] < 1e-25
    moderate = np.abs(a * np.log(x)) < 20  # x^a within exp_neg's accurate range
    np.testing.assert_allclose(out[3][moderate], x[moderate] ** a, rtol=1e-12)
    np.testing.assert_array_equal(out[4], np.clip(x, 0.5, 20.0))
    np.testing.assert_array_equal(out[5], np.where(x > 1.0, x, -x))


def test_gaussian_noise_is_standard_normal():
    draws = np.empty(2_000_001)  # odd size on purpose
    noise.fill_standard_normal(np.random.default_rng(5), draws)
    n = draws.size
    assert abs(draws.mean()) < 4 / np.sqrt(n)
    assert draws.std() == pytest.approx(1.0, abs=4 / np.sqrt(2 * n))
    assert abs(stats.skew(draws)) < 4 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(draws)) < 4 * np.sqrt(24 / n)
    assert stats.kstest(draws, "norm").pvalue > 1e-3
    # the two deviates of one word and neighbours are uncorrelated
    assert abs(np.corrcoef(draws[:-1:2], draws[1::2])[0, 1]) < 4 / np.sqrt(n / 2)
    assert abs(np.corrcoef(draws[:-1], draws[1:])[0, 1]) < 4 / np.sqrt(n)
    # tails: P(|Z| > 3) = 0.0027
    tail = np.mean(np.abs(draws) > 3)
    assert tail == pytest.approx(2 * stats.norm.sf(3), rel=0.05)


_MASK64 = 2**64 - 1


def splitmix64(key: int, j: int) -> int:
    """Word j of SplitMix64 from `key` (Steele, Lea & Flood 2014), in Python integers."""
    z = (key + (j + 1) * 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def box_muller(key: int, words: int) -> np.ndarray:
    """(words, 2) deviates: word j gives √(−2·ln v)·(cos φ, sin φ), v = (hi + ½)/2³² and
    φ = 2π·lo/2³² (hi, lo: its upper and lower 32 bits)."""
    pairs = np.empty((words, 2))
    for j in range(words):
        word = splitmix64(key, j)
        radius = math.sqrt(-2.0 * math.log(((word >> 32) + 0.5) * 2.0**-32))
        angle = 2.0 * math.pi * (word & 0xFFFFFFFF) * 2.0**-32
        pairs[j] = radius * math.cos(angle), radius * math.sin(angle)
    return pairs


@pytest.mark.parametrize("shape", [(1,), (9,), (2, 5), (250, 400)])
def test_gaussian_noise_is_splitmix64_keyed_by_one_draw_through_box_muller(shape):
    # the reference generator is SplitMix64: its published first outputs from seed 1234567
    assert [splitmix64(1234567, j) for j in range(3)] == [
        6457827717110365317,
        3203168211198807973,
        9817491932198370423,
    ]
    seed = sum(shape)
    key = int(np.random.default_rng(seed).integers(0, 2**64, dtype=np.uint64))
    out = np.empty(shape)
    noise.fill_standard_normal(np.random.default_rng(seed), out)
    pairs = box_muller(key, (out.size + 1) // 2)  # an odd size takes the first of the last
    radius = np.repeat(np.hypot(pairs[:, 0], pairs[:, 1]), 2)[: out.size]
    error = np.abs(out.ravel() - pairs.ravel()[: out.size])
    assert np.all(error <= 1e-10 * radius), (error / radius).max()  # the sin, cos series: 1e-10


def test_gaussian_noise_is_determined_by_the_generator():
    a, b, c = np.empty((3, 7, 11))
    noise.fill_standard_normal(np.random.default_rng(1), a)
    noise.fill_standard_normal(np.random.default_rng(1), b)
    noise.fill_standard_normal(np.random.default_rng(2), c)
    np.testing.assert_array_equal(a, b)
    assert not np.any(a == c)
    # one draw of the generator per call: the next call continues the run's stream
    rng = np.random.default_rng(1)
    noise.fill_standard_normal(rng, b)
    reference = np.random.default_rng(1)
    reference.integers(0, 2**64, dtype=np.uint64)
    assert rng.random() == reference.random()


def test_source_fingerprint_changes_with_the_source():
    assert numeric.source_fingerprint(numeric) == numeric.source_fingerprint(numeric)
    assert numeric.source_fingerprint(numeric) != numeric.source_fingerprint(noise)
    # installed without sources: the module's name and coopest's version identify it
    compiled_only = types.ModuleType("coopest.physics.compiled_only")
    compiled_only.__file__ = "/nowhere/compiled_only.py"
    assert numeric.source_fingerprint(compiled_only) == numeric.source_fingerprint(compiled_only)
    assert numeric.source_fingerprint(compiled_only) != numeric.source_fingerprint(numeric)


@numba.njit(error_model="numpy")
def compiled_log_and_exp_neg(x):
    out = np.empty((2, x.size))
    for i in range(x.size):
        out[0, i] = numeric.log(x[i])
        out[1, i] = numeric.exp_neg(x[i])
    return out


def test_compiled_log_is_within_four_ulp_and_exp_neg_holds_beyond_60():
    # ln m's atanh series (module doc) is exact to 1e-17: the compiled ln x is within a few ulp
    # of the correctly rounded one, most sharply tested where |ln m| is largest (m near √2, √½)
    rng = np.random.default_rng(1)
    near = np.sqrt([0.5, 2.0])[:, None] * (1 + rng.uniform(-1e-3, 1e-3, (2, 5000)))
    x = np.concatenate(
        [near.ravel(), rng.uniform(0.5, 2.0, 10_000), 10 ** rng.uniform(-300, 300, 10_000)]
    )
    ln = np.log(x)
    error = np.abs(compiled_log_and_exp_neg(x)[0] - ln)
    assert np.all(error <= 4 * np.spacing(np.abs(ln))), (error / np.spacing(np.abs(ln))).max()
    beyond = np.array([60.0, 61.0, 100.0, 1e6])  # held at exp(−60) beyond 60 (module doc)
    np.testing.assert_allclose(compiled_log_and_exp_neg(beyond)[1], np.exp(-60.0), rtol=1e-9)


@pytest.mark.parametrize(
    ("ufunc", "scalar", "arity"),
    [
        (numeric.c_exp, math.exp, 1),
        (numeric.c_exp2, math.exp2, 1),
        (numeric.c_log, math.log, 1),
        (numeric.c_sin, math.sin, 1),
        (numeric.c_pow, math.pow, 2),
    ],
)
def test_c_library_ufuncs_are_the_c_librarys_functions_bit_for_bit(ufunc, scalar, arity):
    """The same bits as Python's math (the C library) on every element, whatever numpy would
    pick on this CPU; a numpy function in their place fails here on AVX-512 machines."""
    rng = np.random.default_rng(7)
    args = [rng.uniform(0.0, 40.0, 20_000) * rng.choice([-1, 1], 20_000)]
    if scalar in (math.log, math.pow):
        args[0] = np.abs(args[0]) + 1e-300
    if arity == 2:
        args.append(rng.uniform(-3.0, 3.0, 20_000))
    got = ufunc(*args)
    assert got.dtype == np.float64
    expected = np.array([scalar(*values) for values in zip(*args, strict=True)])
    assert np.array_equal(got.view(np.int64), expected.view(np.int64))


def test_the_numpy_helpers_use_the_c_library():
    x = np.random.default_rng(8).uniform(0.01, 50.0, 1000)
    assert np.array_equal(numeric.log(x), [math.log(v) for v in x])
    assert np.array_equal(numeric.exp_neg(x), [math.exp(-v) for v in x])
    assert np.array_equal(numeric.power(x, 0.7), [math.pow(v, 0.7) for v in x])
