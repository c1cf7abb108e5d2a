"""Still-window means of quantised readings (triadcal.identification.static.dequantize),
against windows drawn with a known reading, noise and converter."""

import numpy as np

from triadcal.identification.campaign.covariance import flat_top_lags
from triadcal.identification.campaign.groups import dynamic_white_std
from triadcal.identification.motion.signal import white_noise_std
from triadcal.identification.static.dequantize import (
    dequantized_window_means,
    quantisation_std,
    reading_lsb,
)

#: A 16-bit converter over +-50 m/s^2 (the default scenario's A/D).
LSB = 100.0 / 2**16


def _windows(seed, sigma, n_windows=300, n_samples=500, decimals=6):
    """Windows of rounding-converter samples of known readings y (m/s^2),
    written with ``decimals`` as a campaign file holds them."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(-5.0, 5.0, n_windows)
    windows = []
    for v in y:
        analog = v + sigma * rng.standard_normal(n_samples)
        codes = np.floor(0.5 + (analog + 50.0) / LSB)
        windows.append(np.round(codes * LSB - 50.0, decimals))
    return y, windows


def test_lsb_found_from_values_written_with_six_decimals():
    _, windows = _windows(1, 0.34e-3, n_windows=20)
    assert abs(reading_lsb(windows) - LSB) < 1e-3 * LSB


def test_rounding_error_of_readings_across_thousands_of_codes():
    # A dynamic test's readings span thousands of codes; written with six
    # decimals, the neighbours' differences are off by 0.07 % of an lsb,
    # half a code over 700 codes: the spacing must hold over the whole span.
    rng = np.random.default_rng(3)
    codes = rng.integers(0, 8000, 20000)
    values = np.round(codes * LSB - 50.0, 6)
    np.testing.assert_allclose(quantisation_std(values), LSB / np.sqrt(12.0), rtol=1e-5)
    assert quantisation_std(rng.uniform(-5, 5, 2000)) == 0.0  # not on a lattice
    assert quantisation_std(np.full(50, 1.25)) == 0.0  # one value: nothing to tell


def test_a_quiet_axis_of_a_dynamic_test_keeps_its_rounding_noise():
    # At 2 kHz an axis whose reading drifts slowly and whose noise is far
    # below an lsb holds one code for many samples: the second differences'
    # MAD reads no noise at all, the rounding error (lsb / sqrt(12)) is the floor.
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 9.0, 0.0005)
    analog = np.stack(
        [
            2.0 * np.sin(np.pi * t),  # swings across thousands of codes
            1.0 + 0.3e-3 * rng.standard_normal(t.size),  # dithered: noise 0.2 lsb
            9.7 + 2e-3 * np.sin(0.5 * t) + 0.02e-3 * rng.standard_normal(t.size),
        ],
        axis=1,
    )
    readings = np.round(np.floor(0.5 + (analog + 50.0) / LSB) * LSB - 50.0, 6)
    assert white_noise_std(readings)[2] == 0.0
    floor = dynamic_white_std(readings)
    np.testing.assert_allclose(floor[[0, 2]], LSB / np.sqrt(12.0), rtol=1e-4)
    assert floor[1] >= white_noise_std(readings)[1] > 0.0


def test_readings_off_a_lattice_are_not_taken_as_quantised():
    rng = np.random.default_rng(2)
    windows = [v + 0.3e-3 * rng.standard_normal(400) for v in rng.uniform(-5, 5, 20)]
    assert reading_lsb(windows) is None
    means, _ = dequantized_window_means(windows)
    np.testing.assert_allclose(means, [np.mean(w) for w in windows])


def test_poorly_dithered_means_lose_the_converters_periodic_error():
    # Noise of 0.22 lsb: the plain means are off by up to (lsb / pi)
    # exp(-2 pi^2 0.22^2) ~ 0.19 mm/s^2, ten times the white-noise error.
    sigma = 0.34e-3
    y, windows = _windows(3, sigma)
    means, var = dequantized_window_means(windows)
    plain = np.array([np.mean(w) for w in windows])
    white = sigma / np.sqrt(500)
    plain_rms = np.sqrt(np.mean((plain - y) ** 2))
    rms = np.sqrt(np.mean((means - y) ** 2))
    assert plain_rms > 5 * white
    assert rms < 2.5 * white
    # The reported variance is the error's: z-scores of unit RMS over 300 windows.
    z = (means - y) / np.sqrt(var)
    assert 0.8 < np.sqrt(np.mean(z**2)) < 1.25


def test_well_dithered_means_are_the_plain_means():
    y, windows = _windows(4, 3.0 * LSB, n_windows=30)
    means, _ = dequantized_window_means(windows)
    np.testing.assert_allclose(means, [np.mean(w) for w in windows])


def test_flat_top_lags_follow_the_correlation_length():
    rng = np.random.default_rng(5)
    n = 3000
    white = rng.standard_normal((n, 3))
    assert flat_top_lags(white, np.arange(n), n // 2) <= 4
    # AR(1) with rho = 0.9: the autocorrelation 0.9^m falls below Politis's
    # 2 sqrt(log10(n) / n) = 0.069 at m ~ 25, so 2 m ~ 50 lags.
    ar = np.zeros((n, 3))
    for t in range(1, n):
        ar[t] = 0.9 * ar[t - 1] + white[t]
    assert 30 <= flat_top_lags(ar, np.arange(n), n // 2) <= 90
