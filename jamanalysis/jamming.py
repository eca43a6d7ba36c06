"""Jamming time and the jammed criterion, from thermo time series.

Definitions (SPEC §3):

* **t_jam** is the inflection of the kinetic energy for t > P_damp: the time of steepest
  decrease of log KE(t). log KE is resampled onto a uniform time grid and smoothed with a
  cubic Savitzky–Golay filter whose window spans ``smooth`` time units (default: 5 % of the
  series' duration, at least 7 samples); the filter's first derivative is minimised and the
  minimum refined by a parabola through its neighbours.
* A stage is **jammed** when every controlled stress component is within ``p_tol``
  (relative) of its target and KE/(N P_a d³) < ``ke_tol``, both holding at every sample of
  the last ``window`` time units (several barostat periods), not at one instant.
"""

from __future__ import annotations

import numpy as np

__all__ = ["jamming_time", "jammed_over_window"]


def jamming_time(time, ke, t_min: float = 0.0, smooth: float | None = None) -> float:
    """Time of steepest decrease of log KE for t > ``t_min`` (NaN if undefined).

    Parameters
    ----------
    time, ke
        Thermo time series (any positive KE normalisation: only log-derivatives matter).
    t_min
        Ignore earlier times (use P_damp: the barostat's first swing).
    smooth
        Width of the smoothing window in time units (default 5 % of the duration).
    """
    t = np.asarray(time, dtype=np.float64)
    k = np.asarray(ke, dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(k) & (k > 0)
    t, k = t[ok], k[ok]
    if t.size < 7:
        return float("nan")
    order = np.argsort(t, kind="stable")
    t, k = t[order], k[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, k = t[keep], k[keep]
    if t.size < 7:
        return float("nan")
    grid = np.linspace(t[0], t[-1], t.size)
    dt = grid[1] - grid[0]
    y = np.interp(grid, t, np.log(k))
    span = 0.05 * (grid[-1] - grid[0]) if smooth is None else float(smooth)
    win = max(7, int(round(span / dt)) | 1)
    if win > grid.size:
        win = grid.size if grid.size % 2 else grid.size - 1
    if win < 5:
        return float("nan")
    dy = savgol_derivative(y, win, 3, dt)
    sel = np.flatnonzero(grid > t_min)
    if sel.size < 3:
        return float("nan")
    i = sel[np.argmin(dy[sel])]
    if dy[i] >= 0:
        return float("nan")  # KE never decreases after t_min
    if 0 < i < grid.size - 1:
        a, b, c = dy[i - 1], dy[i], dy[i + 1]
        den = a - 2 * b + c
        if den > 0:
            return float(grid[i] + 0.5 * dt * (a - c) / den)
    return float(grid[i])


def savgol_derivative(y: np.ndarray, window: int, order: int, delta: float) -> np.ndarray:
    """First derivative by Savitzky–Golay smoothing (least-squares polynomial of ``order``
    over a centred ``window`` of samples; at the ends, the polynomial of the first/last
    window evaluated off-centre).

    The same filter as ``scipy.signal.savgol_filter(y, window, order, deriv=1,
    delta=delta, mode="interp")`` (checked in the tests); written here because importing
    ``scipy.signal`` costs about 0.8 s, paid by every ``jamanalyze run`` stage check.
    """
    y = np.asarray(y, dtype=np.float64)
    half = window // 2
    x = np.arange(-half, half + 1, dtype=np.float64)
    proj = np.linalg.pinv(np.vander(x, order + 1, increasing=True))  # window -> poly coefficients
    out = np.empty_like(y)
    # interior: correlation with the derivative row (coefficient of x^1)
    out[half:y.size - half] = np.correlate(y, proj[1], mode="valid") / delta
    # ends: derivative of the fitted polynomial at the off-centre points
    powers = np.arange(1, order + 1)
    for sl, xs in ((slice(0, window), x[:half]), (slice(y.size - window, y.size), x[half + 1:])):
        c = proj @ y[sl]
        d = (c[1:] * powers) @ np.power.outer(xs, powers - 1).T
        if sl.start == 0:
            out[:half] = d / delta
        else:
            out[y.size - half:] = d / delta
    return out


def jammed_over_window(time, stresses: dict, targets: dict, ke_norm, *, pressure: float,
                       p_tol: float = 1e-3, ke_tol: float = 1e-8, window: float) -> tuple[bool, float]:
    """Whether the jammed criterion holds at every sample of the last ``window`` time units.

    Parameters
    ----------
    time
        (T,) times.
    stresses
        Component name → (T,) measured stress (e.g. ``{"pxx": ..., "pxy": ...}``).
    targets
        Component name → target value; a zero target (off-diagonal) is compared with
        ``p_tol * pressure``.
    ke_norm
        (T,) KE / (N P_a d³).
    pressure
        P_a, the scale of the tolerance.

    Returns
    -------
    jammed, since
        Whether it holds over the window, and the earliest time from which it has held
        continuously up to the end (NaN if it does not hold at the end).
    """
    t = np.asarray(time, dtype=np.float64)
    good = np.asarray(ke_norm, dtype=np.float64) < ke_tol
    for name, target in targets.items():
        s = np.asarray(stresses[name], dtype=np.float64)
        scale = abs(target) if target != 0 else abs(pressure)
        good &= np.abs(s - target) <= p_tol * scale
    if t.size == 0 or not good[-1]:
        return False, float("nan")
    bad = np.flatnonzero(~good)
    first = 0 if bad.size == 0 else bad[-1] + 1
    since = float(t[first])
    return bool(t[-1] - since >= window), since
