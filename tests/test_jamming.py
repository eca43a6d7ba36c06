import numpy as np
import pytest

from jamanalysis.jamming import jamming_time, jammed_over_window


@pytest.mark.parametrize("t0,w", [(40.0, 3.0), (120.0, 10.0), (300.0, 25.0)])
def test_jamming_time_of_known_inflection(t0, w):
    # log KE falls by 20 decades along a tanh step centred at t0: steepest at t0
    t = np.arange(0.0, 4 * t0, 0.5)
    rng = np.random.default_rng(3)
    log_ke = -5 - 23 * (1 + np.tanh((t - t0) / w)) + rng.normal(0, 0.05, t.size)
    tj = jamming_time(t, np.exp(log_ke), t_min=2.25)
    assert tj == pytest.approx(t0, rel=0.02)


def test_jamming_time_ignores_the_first_barostat_swing():
    t = np.arange(0.0, 200.0, 0.2)
    log_ke = -3 - 20 * (1 + np.tanh((t - 100) / 8))
    log_ke[t < 5] -= 50 * np.exp(-t[t < 5])  # violent early transient
    assert jamming_time(t, np.exp(log_ke), t_min=5.0) == pytest.approx(100, rel=0.02)


def test_jamming_time_undefined_cases():
    assert np.isnan(jamming_time([0, 1, 2], [1, 1, 1]))
    t = np.linspace(0, 10, 100)
    assert np.isnan(jamming_time(t, np.exp(t)))  # never decreases


def test_jammed_needs_the_whole_window():
    t = np.arange(0, 100.0, 1.0)
    p = np.where(t < 60, 2e-3, 1e-3 * (1 + 1e-4))
    ke = np.where(t < 60, 1.0, 1e-10)
    ok, since = jammed_over_window(t, {"pxx": p, "pxy": 0 * p}, {"pxx": 1e-3, "pxy": 0.0}, ke,
                                   pressure=1e-3, window=30.0)
    assert ok and since == 60.0
    ok, _ = jammed_over_window(t, {"pxx": p}, {"pxx": 1e-3}, ke, pressure=1e-3, window=45.0)
    assert not ok
    p2 = p.copy()
    p2[-1] = 1.1e-3  # crossing at the last sample: not jammed
    ok, since = jammed_over_window(t, {"pxx": p2}, {"pxx": 1e-3}, ke, pressure=1e-3, window=10.0)
    assert not ok and np.isnan(since)


@pytest.mark.parametrize("window,order", [(7, 3), (21, 3), (11, 2)])
def test_savgol_derivative_equals_scipy(window, order):
    from scipy.signal import savgol_filter

    from jamanalysis.jamming import savgol_derivative

    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=200))
    ours = savgol_derivative(y, window, order, 0.5)
    ref = savgol_filter(y, window, order, deriv=1, delta=0.5, mode="interp")
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9)
