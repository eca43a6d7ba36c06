"""Structure of the particle centres in a periodic (triclinic) cell: the radial
distribution function g(r) and the static structure factor S(q).

* g(r) = V / (N (N − 1)) Σ_{i≠j} δ(r − |r_ij|) / (4π r²) over minimum-image distances, as
  a histogram: the number of ordered pairs in each bin divided by N (N − 1) / V times the
  shell's volume (4π/3)(r₂³ − r₁³); g → 1 at large r for any N. Computed by freud's
  ``freud.density.RDF`` (``normalization_mode="finite_size"``; float32 positions, so
  distances carry ~1e-7 relative rounding and a pair that close to a bin edge may fall in
  the neighbouring bin). r_max is at most half the smallest distance between opposite
  faces (minimum image).
* S(q) = (1/N) |Σ_j exp(i q·r_j)|², averaged over the wave vectors of the cell's
  reciprocal lattice, q = 2π h⁻ᵀ m (m integer, one of each ±q pair: S(−q) = S(q)), in
  bins of |q|. With ``vectors_per_bin`` set, each vector is kept with probability
  min(1, K / ⟨number in its bin⟩) from a generator seeded by ``seed``: about K vectors per
  bin, and the same ones on every call. The phases 2π m·s are formed from fractional
  coordinates in float64 and reduced modulo 2π, the sines and cosines taken in float32
  (S to ~1e-5 relative). freud 3.4's ``StaticStructureFactorDirect`` is not used: it
  samples only the wave vectors with m ≥ 0 (one octant of directions) and prunes them with
  an unseeded generator, so that two calls give different S(q).

Only cells periodic in all three dimensions are accepted. A cell that is not LAMMPS's
upper-triangular form (from ase, say) is rotated into it (QR): distances and |q| do not
change.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError, ParameterError
from .frame import Frame

__all__ = ["require_freud", "radial_distribution", "structure_factor", "structure"]

#: Default bin width of g(r), in mean diameters.
RDF_BIN = 0.02
#: Default r_max of g(r), in mean diameters (capped by half the smallest cell width).
RDF_RANGE = 5.0
#: Default q_max of S(q), times 1 / mean diameter (the first three peaks of a packing,
#: near q d = 7, 13 and 19).
SQ_RANGE = 20.0
#: Default wave vectors per |q| bin: S(q) of one vector scatters by ~100 % in a disordered
#: packing, so a bin's mean by ~1/sqrt(50) = 14 %; the cost is N × bins × 50 sines and cosines.
SQ_VECTORS = 50


def require_freud():
    """The ``freud`` module.

    Raises
    ------
    ImportError
        freud is not installed (with the command that installs it).
    """
    try:
        import freud
    except ImportError:
        raise ImportError("g(r) needs freud: pip install freud-analysis "
                          "(or pip install 'jamanalysis[structure]')") from None
    return freud


def _periodic_cell(frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    """(R, s): an upper-triangular cell matrix with positive diagonal (columns are the
    edge vectors) and the fractional coordinates wrapped into [0, 1)."""
    box = frame.box
    if not box.periodic.all():
        raise InputError(frame.source, f"g(r) and S(q) need a cell periodic in x, y and z, not "
                         f"{' '.join(box.boundary)}", f"timestep {frame.timestep}")
    h = np.asarray(box.h, dtype=np.float64)
    if np.any(np.tril(h, -1) != 0) or np.any(np.diag(h) <= 0):
        _, r = np.linalg.qr(h)
        r = np.sign(np.diag(r))[:, None] * r
    else:
        r = h.copy()
    s = box.to_fractional(frame.positions)
    s -= np.floor(s)
    s[s >= 1.0] = 0.0
    return r, s


def radial_distribution(frame: Frame, r_max: float | None = None, bins: int | None = None) -> dict:
    """g(r) of the particle centres (module docstring).

    Parameters
    ----------
    r_max
        Largest distance (default: 5 mean diameters, at most half the smallest cell width).
    bins
        Number of equal bins on [0, r_max] (default: about 0.02 mean diameters wide).

    Returns
    -------
    dict
        ``r`` (bin centres), ``g``, ``r_edges`` (bins + 1 values), ``r_max``.

    Raises
    ------
    ImportError
        freud is not installed.
    ParameterError
        ``r_max`` beyond half the smallest cell width, ``bins`` < 1.
    InputError
        A cell not periodic in all three dimensions, fewer than two particles.
    """
    freud = require_freud()
    cell, s = _periodic_cell(frame)
    if frame.n < 2:
        raise InputError(frame.source, "g(r) needs at least two particles", f"timestep {frame.timestep}")
    half = 0.5 * float(frame.box.perpendicular_widths.min())
    d = 2.0 * float(np.mean(frame.radii))
    if r_max is None:
        r_max = min(RDF_RANGE * d, half * (1.0 - 1e-6))
    elif not 0 < r_max < half:
        raise ParameterError("r_max", f"must be in (0, {half:g}) (half the smallest cell width), not {r_max!r}")
    if bins is None:
        bins = max(1, math.ceil(r_max / (RDF_BIN * d)))
    elif int(bins) != bins or bins < 1:
        raise ParameterError("bins", f"must be a positive integer, not {bins!r}")
    fbox = freud.box.Box.from_matrix(cell)
    centred = s - 0.5
    pts = np.ascontiguousarray(np.einsum("ka,ba->kb", centred, cell), dtype=np.float32)
    rdf = freud.density.RDF(bins=int(bins), r_max=float(r_max), normalization_mode="finite_size")
    rdf.compute(system=(fbox, pts), reset=True)
    edges = np.linspace(0.0, float(r_max), int(bins) + 1)
    return {"r": 0.5 * (edges[1:] + edges[:-1]), "g": np.asarray(rdf.rdf, dtype=np.float64),
            "r_edges": edges, "r_max": float(r_max)}


def _wave_vectors(cell: np.ndarray, edges: np.ndarray, per_bin: int | None, seed: int):
    """Integer m (one of each ±m) with |2π h⁻ᵀ m| in [edges[0], edges[-1]), thinned to
    about ``per_bin`` per bin (None: all); returns (m, |q|, bin index)."""
    recip = 2.0 * np.pi * np.linalg.inv(cell).T  # columns: reciprocal edge vectors
    q_lo, q_hi = float(edges[0]), float(edges[-1])
    lengths = np.linalg.norm(cell, axis=0)
    mmax = [int(math.floor(q_hi * lengths[d] / (2.0 * np.pi))) for d in range(3)]
    volume = abs(float(np.linalg.det(cell)))
    # the expected number of (half-space) vectors per bin: shell volume / reciprocal cell
    expected = (4.0 / 3.0) * np.pi * np.diff(edges ** 3) * volume / (2.0 * np.pi) ** 3 / 2.0
    keep_p = np.ones_like(expected) if per_bin is None else np.minimum(1.0, per_bin / np.maximum(expected, 1e-300))
    rng = np.random.default_rng(seed)
    g2, g3 = np.meshgrid(np.arange(-mmax[1], mmax[1] + 1), np.arange(-mmax[2], mmax[2] + 1), indexing="ij")
    g2, g3 = g2.ravel(), g3.ravel()
    ms, qs, bs = [], [], []
    for m1 in range(0, mmax[0] + 1):
        if m1 == 0:  # half space: m1 > 0, or m1 = 0 and (m2 > 0, or m2 = 0 and m3 > 0)
            half = (g2 > 0) | ((g2 == 0) & (g3 > 0))
            a2, a3 = g2[half], g3[half]
        else:
            a2, a3 = g2, g3
        m = np.column_stack([np.full(a2.shape, m1), a2, a3])
        k = np.einsum("ka,ba->kb", m.astype(np.float64), recip)
        q = np.sqrt(np.einsum("ka,ka->k", k, k))
        sel = (q >= q_lo) & (q < q_hi)
        m, q = m[sel], q[sel]
        b = np.minimum(np.searchsorted(edges, q, side="right") - 1, edges.size - 2)
        if per_bin is not None:
            u = rng.random(q.shape[0])
            sel = u < keep_p[b]
            m, q, b = m[sel], q[sel], b[sel]
        ms.append(m)
        qs.append(q)
        bs.append(b)
    return np.concatenate(ms), np.concatenate(qs), np.concatenate(bs)


def structure_factor(frame: Frame, q_max: float | None = None, bins: int | None = None, *,
                     q_min: float = 0.0, vectors_per_bin: int | None = SQ_VECTORS, seed: int = 0) -> dict:
    """S(q) of the particle centres (module docstring).

    Parameters
    ----------
    q_max
        Largest |q| (default 20 / mean diameter).
    bins
        Number of equal bins on [q_min, q_max) (default: bins one reciprocal-lattice
        spacing 2π / L wide, L the largest cell edge).
    q_min
        Smallest |q| (default 0; q = 0 itself is never included).
    vectors_per_bin
        About this many wave vectors per bin (None: every vector of the reciprocal
        lattice in range, N operations each).
    seed
        Seed of the thinning.

    Returns
    -------
    dict
        ``q`` (bin centres), ``S`` (NaN in a bin without wave vectors), ``q_edges``,
        ``n_vectors`` (wave vectors per bin).

    Raises
    ------
    ParameterError
        A bad range, ``bins`` or ``vectors_per_bin``.
    InputError
        A cell not periodic in all three dimensions.
    """
    cell, s = _periodic_cell(frame)
    d = 2.0 * float(np.mean(frame.radii)) if frame.n else 1.0
    if q_max is None:
        q_max = SQ_RANGE / d
    if not 0 <= q_min < q_max or not math.isfinite(q_max):
        raise ParameterError("q_max", f"need 0 <= q_min < q_max, not q_min = {q_min!r}, q_max = {q_max!r}")
    if bins is None:
        dq = 2.0 * np.pi / float(np.linalg.norm(cell, axis=0).max())
        bins = max(1, math.ceil((q_max - q_min) / dq))
    elif int(bins) != bins or bins < 1:
        raise ParameterError("bins", f"must be a positive integer, not {bins!r}")
    if vectors_per_bin is not None and (int(vectors_per_bin) != vectors_per_bin or vectors_per_bin < 1):
        raise ParameterError("vectors_per_bin", f"must be a positive integer or None, not {vectors_per_bin!r}")
    edges = np.linspace(float(q_min), float(q_max), int(bins) + 1)
    m, _, b = _wave_vectors(cell, edges, vectors_per_bin, seed)
    sk = _intensities(s, m.astype(np.float64))
    counts = np.bincount(b, minlength=int(bins))
    sums = np.bincount(b, sk, minlength=int(bins))
    with np.errstate(invalid="ignore", divide="ignore"):
        S = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return {"q": 0.5 * (edges[1:] + edges[:-1]), "S": S, "q_edges": edges, "n_vectors": counts}


def _intensities(s: np.ndarray, m: np.ndarray, rows: int = 512, cols: int = 512) -> np.ndarray:
    """|Σ_j exp(2πi m·s_j)|² / N for each row of ``m``.

    m·s is formed and reduced modulo 1 in float64, then 2π(m·s mod 1) goes through
    float32 cos and sin, summed in float64 (numpy's float32 trigonometry is vectorised:
    at N = 25,600 this takes 0.6 s per 1000 wave vectors against 6 s in float64, and S
    differs from the float64 sums by ~1e-5 relative: measured). Blocks of ``rows``
    particles × ``cols`` vectors stay in cache.
    """
    n = s.shape[0]
    out = np.empty(m.shape[0])
    x = np.empty((rows, cols))
    ph = np.empty((rows, cols), dtype=np.float32)
    for c0 in range(0, m.shape[0], cols):
        mt = np.ascontiguousarray(m[c0:c0 + cols].T)
        kc = mt.shape[1]
        re = np.zeros(kc)
        im = np.zeros(kc)
        for r0 in range(0, n, rows):
            sb = s[r0:r0 + rows]
            xx = x[:sb.shape[0], :kc]
            np.multiply(sb[:, 0:1], mt[0], out=xx)
            xx += sb[:, 1:2] * mt[1]
            xx += sb[:, 2:3] * mt[2]
            xx -= np.floor(xx)
            xx *= 2.0 * np.pi
            p = ph[:sb.shape[0], :kc]
            p[...] = xx
            re += np.cos(p).sum(axis=0, dtype=np.float64)
            im += np.sin(p).sum(axis=0, dtype=np.float64)
        out[c0:c0 + kc] = (re * re + im * im) / max(n, 1)
    return out


def _listed(a) -> list:
    return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, dtype=np.float64)]


def structure(frame: Frame, *, r_max: float | None = None, r_bins: int | None = None,
              q_max: float | None = None, q_bins: int | None = None,
              vectors_per_bin: int | None = SQ_VECTORS, seed: int = 0) -> dict:
    """g(r) and S(q) of one frame as a JSON-ready record (``jamanalyze analyze
    --structure``): ``timestep``, ``n_particles``, ``density`` (N / V), ``r``, ``g``,
    ``q``, ``S`` (null in an empty bin) and ``n_vectors``."""
    g = radial_distribution(frame, r_max, r_bins)
    sq = structure_factor(frame, q_max, q_bins, vectors_per_bin=vectors_per_bin, seed=seed)
    return {"timestep": int(frame.timestep), "n_particles": frame.n, "density": frame.n / frame.box.volume,
            "r": _listed(g["r"]), "g": _listed(g["g"]), "q": _listed(sq["q"]), "S": _listed(sq["S"]),
            "n_vectors": [int(c) for c in sq["n_vectors"]]}
