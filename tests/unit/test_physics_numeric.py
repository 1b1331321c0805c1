"""The compiled twins of the numpy helpers, and the vectorised Gaussian noise."""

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
