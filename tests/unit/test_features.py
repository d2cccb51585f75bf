import numpy as np
import pytest

from models.features import (
    IncrementalStats,
    prefix_features,
    statistical_features,
    wavelet_band_energies,
    wavelet_energy,
    wavelet_level,
)


def force_signal(n=1500, seed=0):
    """A rising-and-falling contact force with noise, like an intentional segment (N)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    return np.abs(2.0 * np.sin(np.pi * t / t[-1]) ** 2 + 0.05 * rng.standard_normal(n)) + 1e-3


def test_batch_features_closed_form():
    p = np.array([1.0, 3.0, 2.0, 6.0])
    mu, var, iv, e, mv, wl, aac = statistical_features(p)
    assert mu == 3.0 and iv == 12.0 and e == 50.0 and mv == 6.0
    assert var == pytest.approx(((1 - 3) ** 2 + 0 + 1 + 9) / 3)
    assert wl == 2 + 1 + 4 and aac == pytest.approx(7 / 3)
    np.testing.assert_array_equal(statistical_features([2.5]), [2.5, 0, 2.5, 6.25, 2.5, 0, 0])


def test_incremental_equals_batch_at_every_time():
    p = force_signal()
    inc = IncrementalStats()
    for k, s in enumerate(p):
        inc.update(s)
        if k % 7 == 0 or k < 5:
            np.testing.assert_allclose(inc.values(), statistical_features(p[: k + 1]), rtol=1e-9, atol=1e-15)


def test_prefix_features_equal_batch_at_every_prefix():
    p = force_signal(800, seed=3)
    pf = prefix_features(p)
    assert pf.shape == (800, 7)
    batch = np.array([statistical_features(p[: k + 1]) for k in range(800)])
    np.testing.assert_allclose(pf, batch, rtol=1e-9, atol=1e-15)


def test_prefix_features_constant_signal_has_zero_variance():
    pf = prefix_features(np.full(100, 0.7))
    assert np.all(pf[:, 1] == 0.0) and np.all(pf[:, 5] == 0.0)


@pytest.mark.parametrize("n", [512, 1024, 1536, 2048, 8])
def test_wavelet_energy_conserved_when_length_divisible(n):
    p = force_signal(n, seed=n)
    e = wavelet_band_energies(p)
    assert e.sum() == pytest.approx(float(np.dot(p, p)), rel=1e-9)  # Eq. 2.67 = Eq. 2.68
    pct = wavelet_energy(p)
    assert pct.sum() == pytest.approx(100.0, rel=1e-12)


def test_short_buffer_uses_deepest_level_and_zero_bands():
    p = force_signal(40)
    assert wavelet_level(40) == 5
    e = wavelet_band_energies(p)
    assert np.all(e[5:9] == 0.0) and e[9] > 0
    assert wavelet_level(1) == 0
    np.testing.assert_array_equal(wavelet_energy(np.array([2.0])), [0] * 9 + [100.0])


def test_odd_length_periodization_adds_the_repeated_last_sample():
    p = force_signal(101)
    e = wavelet_band_energies(p, levels=1)
    assert e.sum() == pytest.approx(np.dot(p, p) + p[-1] ** 2, rel=1e-12)
    assert wavelet_energy(p).sum() == pytest.approx(100.0)


def test_haar_bands_of_a_constant_and_an_alternating_signal():
    # constant: all energy in the approximation; alternating ±1: all in cD1
    np.testing.assert_allclose(wavelet_energy(np.ones(1024)), [0] * 9 + [100], atol=1e-9)
    alt = np.tile([1.0, -1.0], 512)
    np.testing.assert_allclose(wavelet_energy(alt), [100] + [0] * 9, atol=1e-9)
