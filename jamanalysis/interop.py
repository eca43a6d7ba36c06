"""Conversions between :class:`~jamanalysis.frame.Frame` and ase / MDAnalysis, and frames
from any trajectory those libraries read.

ase and MDAnalysis are optional (``pip install jamanalysis[interop]``); they are imported
only inside these functions.

Conventions
    * **No unit conversion** is done here: numbers keep the frame's units (ase's eV/Å/amu
      system is not applied). MDAnalysis itself converts some formats on reading (XTC/TRR
      store nm and are read as Å).
    * **Origin.** Neither library has a cell origin, so positions are shifted by −origin on
      the way out; the origin is kept (``atoms.info["origin"]``, the MDAnalysis timestep's
      ``ts.data["origin"]``) and added back on the way in. LAMMPS boundary flags are kept
      as ``atoms.info["boundary"]`` / ``ts.data["boundary"]`` (ase's ``pbc`` and the
      MDAnalysis box cannot tell ``fm`` from ``ff``).
    * **MDAnalysis is for interop only**: it stores coordinates, velocities and the box
      (as lengths and angles) in float32, and its box is always in the standard orientation
      (a along x, b in the xy plane). A general (rotated) cell is rotated into that
      orientation on the way out; the rotation is kept in ``ts.data["rotation"]`` and
      undone by :func:`from_mdanalysis`.
    * Angular velocities (``omegas``) go to ase as ``atoms.arrays["omega"]``; MDAnalysis has
      no place for them and drops them.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
import warnings
from typing import Iterator

import numpy as np

from .box import Box
from .errors import InputError
from .frame import Frame

__all__ = ["to_ase", "from_ase", "to_mdanalysis", "from_mdanalysis", "iter_trajectory"]

_ASE_FORMATS = {"extxyz", "xyz", "traj", "json", "db", "cfg", "vasp", "poscar", "contcar",
                "cif", "lammps-data", "lammps-dump-text", "espresso-in", "gen", "res", "proteindatabank"}


def _import_ase():
    try:
        import ase
        import ase.io
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("ase is needed for this conversion: pip install 'jamanalysis[interop]'") from None
    return ase


def _import_mda():
    try:
        import MDAnalysis
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("MDAnalysis is needed for this conversion: "
                          "pip install 'jamanalysis[interop]'") from None
    return MDAnalysis


def _radii(radii, n: int, source) -> np.ndarray:
    try:
        r = np.asarray(radii, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(source, f"radii must be a number or an array of {n} numbers") from None
    if r.ndim == 0:
        r = np.full(n, float(r))
    r = r.reshape(-1) if r.ndim == 1 else r
    if r.shape != (n,):
        raise InputError(source, f"{r.size} radii given for {n} particles")
    return r.copy()


def _flags(text) -> tuple[str, str, str] | None:
    """LAMMPS boundary flags from a string like ``"pp pp fm"``; None if not such a string."""
    if not isinstance(text, str):
        return None
    flags = tuple(text.split())
    if len(flags) == 3 and all(len(f) == 2 and set(f) <= set("pfsm") for f in flags):
        return flags
    return None


def _boundary(info_boundary, pbc) -> tuple[str, str, str]:
    """Boundary flags from a stored string (if consistent with pbc), else from pbc."""
    pbc = np.broadcast_to(np.asarray(pbc, dtype=bool), 3)
    flags = _flags(info_boundary)
    if flags is not None and all((f == "pp") == bool(b) for f, b in zip(flags, pbc)):
        return flags
    return tuple("pp" if b else "ff" for b in pbc)


def _int_types(types) -> np.ndarray | None:
    """Integer types from labels when every label is an integer, else None."""
    if types is None:
        return None
    a = np.asarray(types)
    if a.dtype.kind in "iu":
        return a.astype(np.int64)
    try:
        return np.array([int(str(t)) for t in a], dtype=np.int64)
    except ValueError:
        return None


# --------------------------------------------------------------------------------------
# ase
# --------------------------------------------------------------------------------------
def to_ase(frame: Frame, symbols=None):
    """The frame as an :class:`ase.Atoms`.

    Positions are shifted by −origin (``atoms.info["origin"]`` keeps it); the cell rows are
    the edge vectors; ``pbc`` follows the periodic dimensions. Per-particle data:
    ``arrays["radius"]``, ``arrays["id"]``, ``arrays["type"]`` and ``arrays["omega"]`` when
    present, masses (only when the frame has them), velocities as ase momenta.
    ``atoms.info`` also holds ``timestep`` and ``boundary`` (the LAMMPS flags).

    ``symbols``: chemical symbols for ase (a string for all, a sequence, or a mapping
    type → symbol); default ``"X"`` (ase's dummy element).
    """
    ase = _import_ase()
    n = frame.n
    box = frame.box
    if symbols is None:
        syms = ["X"] * n
    elif isinstance(symbols, str):
        syms = [symbols] * n
    elif isinstance(symbols, dict):
        if frame.types is None:
            raise InputError(frame.source, "symbols given by type but the frame has no types")
        try:
            syms = [symbols[int(t)] for t in frame.types]
        except KeyError as e:
            raise InputError(frame.source, f"no symbol given for type {e.args[0]}") from None
    else:
        syms = list(symbols)
        if len(syms) != n:
            raise InputError(frame.source, f"{len(syms)} symbols given for {n} particles")
    atoms = ase.Atoms(symbols=syms, positions=np.asarray(frame.positions) - box.origin,
                      cell=box.cell, pbc=box.periodic)
    atoms.new_array("radius", np.asarray(frame.radii, dtype=np.float64).copy())
    atoms.new_array("id", np.asarray(frame.ids, dtype=np.int64).copy())
    if frame.types is not None:
        atoms.new_array("type", np.asarray(frame.types, dtype=np.int64).copy())
    if frame.omegas is not None:
        atoms.new_array("omega", np.asarray(frame.omegas, dtype=np.float64).copy())
    if frame.masses is not None:
        atoms.set_masses(np.asarray(frame.masses, dtype=np.float64))
    if frame.velocities is not None:
        atoms.set_velocities(np.asarray(frame.velocities, dtype=np.float64))  # momenta = m v
    atoms.info["origin"] = box.origin.copy()
    atoms.info["boundary"] = " ".join(box.boundary)
    atoms.info["timestep"] = int(frame.timestep)
    return atoms


def from_ase(atoms, radii=None, timestep: int | None = None, source=None) -> Frame:
    """A frame from an :class:`ase.Atoms`.

    ``radii``: a number or an (N,) array; default ``atoms.arrays["radius"]`` (an
    :class:`InputError` if neither). The cell becomes the box with origin
    ``atoms.info["origin"]`` (default 0), which is also added to the positions (the inverse
    of :func:`to_ase`). Velocities are taken when the atoms have momenta; masses when they
    were set explicitly; ids from ``arrays["id"]`` (default 1..N); types from
    ``arrays["type"]``; ``timestep`` defaults to ``atoms.info["timestep"]`` or 0.
    """
    source = source if source is not None else atoms.info.get("source")
    n = len(atoms)
    if n == 0:
        raise InputError(source, "no atoms")
    if radii is None:
        if "radius" not in atoms.arrays:
            raise InputError(source, "no radii: pass radii= or set atoms.arrays['radius']")
        radii = atoms.arrays["radius"]
    r = _radii(radii, n, source)
    cell = np.asarray(atoms.cell[:], dtype=np.float64)
    if not np.all(np.isfinite(cell)) or abs(np.linalg.det(cell)) == 0.0:
        raise InputError(source, "atoms have no 3-d cell (cell vectors are zero or degenerate)")
    try:
        origin = np.asarray(atoms.info.get("origin", np.zeros(3)), dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise InputError(source, "atoms.info['origin'] is not a 3-vector") from None
    box = Box(h=cell.T, origin=origin, boundary=_boundary(atoms.info.get("boundary"), atoms.pbc))
    if "id" in atoms.arrays:
        ids = np.asarray(atoms.arrays["id"], dtype=np.int64).copy()
    else:
        ids = np.arange(1, n + 1, dtype=np.int64)
    types = _int_types(atoms.arrays["type"]) if "type" in atoms.arrays else None
    omegas = (np.asarray(atoms.arrays["omega"], dtype=np.float64).reshape(n, 3).copy()
              if "omega" in atoms.arrays else None)
    masses = np.asarray(atoms.get_masses(), dtype=np.float64).copy() if atoms.has("masses") else None
    velocities = (np.asarray(atoms.get_velocities(), dtype=np.float64).copy()
                  if atoms.has("momenta") else None)
    if timestep is None:
        try:
            timestep = int(atoms.info.get("timestep", 0))
        except (TypeError, ValueError):
            timestep = 0
    frame = Frame(timestep=int(timestep), box=box, ids=ids,
                  positions=np.asarray(atoms.positions, dtype=np.float64) + origin, radii=r,
                  masses=masses, velocities=velocities, omegas=omegas, types=types,
                  source=None if source is None else os.fspath(source))
    return frame.validate()


# --------------------------------------------------------------------------------------
# MDAnalysis
# --------------------------------------------------------------------------------------
def _standard_orientation(h: np.ndarray, source=None) -> np.ndarray | None:
    """Rotation Q with h = Q R, R upper-triangular with positive diagonal (the orientation
    MDAnalysis builds from lengths and angles); None if h already is such an R."""
    if np.all(np.tril(h, -1) == 0) and np.all(np.diag(h) > 0):
        return None
    q, r = np.linalg.qr(h)
    s = np.sign(np.diag(r))
    s[s == 0] = 1.0
    q = q * s
    if np.linalg.det(q) < 0:
        raise InputError(source, "a left-handed cell cannot be given to MDAnalysis")
    return q


def to_mdanalysis(frame: Frame):
    """The frame as a one-frame :class:`MDAnalysis.Universe` (in memory).

    Positions (shifted by −origin) and velocities go to float32; ``dimensions`` are
    ``frame.box.dimensions``; topology attributes ``ids``, ``radii``, ``masses`` (if any)
    and ``types`` (if any, as strings). ``ts.data`` keeps ``origin``, ``boundary`` and
    ``step``. For interop only: float32 precision.
    """
    mda = _import_mda()
    box = frame.box
    q = _standard_orientation(box.h, frame.source)
    x = np.asarray(frame.positions, dtype=np.float64) - box.origin
    v = None if frame.velocities is None else np.asarray(frame.velocities, dtype=np.float64)
    if q is not None:
        x = x @ q  # rows: q.T @ x
        v = None if v is None else v @ q
    u = mda.Universe.empty(frame.n, trajectory=True, velocities=v is not None)
    u.atoms.positions = x
    if v is not None:
        u.atoms.velocities = v
    u.dimensions = box.dimensions
    u.add_TopologyAttr("ids", np.asarray(frame.ids, dtype=np.int64))
    u.add_TopologyAttr("radii", np.asarray(frame.radii, dtype=np.float64))
    if frame.masses is not None:
        u.add_TopologyAttr("masses", np.asarray(frame.masses, dtype=np.float64))
    if frame.types is not None:
        u.add_TopologyAttr("types", [str(int(t)) for t in frame.types])
    ts = u.trajectory.ts
    ts.data["origin"] = box.origin.copy()
    ts.data["boundary"] = " ".join(box.boundary)
    ts.data["step"] = int(frame.timestep)
    if q is not None:
        ts.data["rotation"] = q
    return u


def from_mdanalysis(universe, radii=None, frame: int | None = None, source=None) -> Frame:
    """A frame from an :class:`MDAnalysis.Universe`: its current timestep, or trajectory
    frame ``frame`` (the universe is moved there).

    Positions and velocities become float64; the box comes from ``ts.dimensions`` (via
    :func:`MDAnalysis.lib.mdamath.triclinic_vectors`), with ``ts.data["origin"]`` /
    ``["boundary"]`` / ``["rotation"]`` applied when present (see :func:`to_mdanalysis`).
    ``radii``: a number or (N,) array, default the universe's ``radii`` attribute.
    Ids from ``ids`` (default 1..N), masses when all positive, types when integer labels.
    """
    _import_mda()
    from MDAnalysis.lib.mdamath import triclinic_vectors

    if source is None:
        source = getattr(universe, "filename", None) or getattr(universe.trajectory, "filename", None)
    try:
        ts = universe.trajectory[frame] if frame is not None else universe.trajectory.ts
    except (IndexError, TypeError) as e:
        raise InputError(source, f"no trajectory frame {frame!r} ({e})") from None
    atoms = universe.atoms
    n = len(atoms)
    if n == 0:
        raise InputError(source, "no atoms")
    if radii is None:
        if not hasattr(atoms, "radii"):
            raise InputError(source, "no radii: pass radii= (the universe has no radii attribute)")
        radii = atoms.radii
    r = _radii(radii, n, source)
    dims = ts.dimensions
    if dims is None or not np.all(np.isfinite(dims)) or np.any(np.asarray(dims)[:3] <= 0):
        raise InputError(source, "trajectory frame has no unit cell", f"frame {ts.frame}")
    cell = np.asarray(triclinic_vectors(np.asarray(dims, dtype=np.float64)), dtype=np.float64)
    x = np.asarray(ts.positions, dtype=np.float64)
    v = np.asarray(ts.velocities, dtype=np.float64) if ts.has_velocities else None
    q = ts.data.get("rotation")
    if q is not None:
        q = np.asarray(q, dtype=np.float64)
        cell = cell @ q.T
        x = x @ q.T
        v = None if v is None else v @ q.T
    origin = np.asarray(ts.data.get("origin", np.zeros(3)), dtype=np.float64).reshape(3)
    boundary = _flags(ts.data.get("boundary")) or ("pp", "pp", "pp")
    box = Box(h=cell.T, origin=origin, boundary=boundary)
    ids = (np.asarray(atoms.ids, dtype=np.int64).copy() if hasattr(atoms, "ids")
           else np.arange(1, n + 1, dtype=np.int64))
    masses = None
    if hasattr(atoms, "masses"):
        m = np.asarray(atoms.masses, dtype=np.float64)
        if np.all(m > 0):
            masses = m.copy()
    types = _int_types(atoms.types) if hasattr(atoms, "types") else None
    step = ts.data.get("step", ts.frame)
    try:
        step = int(step)
    except (TypeError, ValueError):
        step = int(ts.frame)
    out = Frame(timestep=step, box=box, ids=ids, positions=x + origin, radii=r, masses=masses,
                velocities=v, types=types, source=None if source is None else os.fspath(source))
    return out.validate()


# --------------------------------------------------------------------------------------
# trajectories
# --------------------------------------------------------------------------------------
def _ext(path: str) -> str:
    name = os.path.basename(path).lower()
    for z in (".gz", ".bz2", ".xz"):
        if name.endswith(z):
            name = name[: -len(z)]
    return name.rsplit(".", 1)[-1] if "." in name else ""


def _quiet_next(it):
    """next(it) with the libraries' warnings silenced (only during the call)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return next(it)


def _short(e: Exception) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0]}" if text else type(e).__name__


@contextlib.contextmanager
def _mda_del_errors_ignored():
    """Drop the errors that MDAnalysis readers raise from ``__del__`` when their
    constructor failed on a bad file (they would print 'Exception ignored in ...')."""
    previous = sys.unraisablehook

    def hook(unraisable):
        if not str(getattr(unraisable.object, "__module__", "")).startswith("MDAnalysis"):
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous


def _mda_universe_raw(path: str, fmt):
    mda = _import_mda()
    kw = {} if fmt is None else {"format": fmt, "topology_format": fmt}
    try:
        return mda.Universe(path, to_guess=(), **kw)
    except Exception:  # noqa: BLE001 - no topology in this format: read coordinates only
        pass
    from MDAnalysis.coordinates.core import get_reader_for
    reader = get_reader_for(path, format=fmt)(path)
    n = reader.n_atoms
    reader.close()
    u = mda.Universe.empty(n, trajectory=False)
    u.load_new(path, format=fmt)
    return u


def _mda_universe(path: str, fmt):
    """A universe for path: with its own topology when the format has one, else an empty
    topology of the right size with the coordinate file loaded (DCD, XTC, TRR, ...).
    Raises InputError if MDAnalysis cannot open the file."""
    _import_mda()
    message = None
    with _mda_del_errors_ignored(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return _mda_universe_raw(path, fmt)
        except Exception as e:  # noqa: BLE001 - any reader failure is bad input
            message = _short(e)
        gc.collect()  # half-made readers go now, while their __del__ errors are ignored
    raise InputError(path, f"MDAnalysis cannot read this trajectory ({message})")


def iter_trajectory(path: str | os.PathLike, radii=None, *, engine: str = "auto",
                    format: str | None = None) -> Iterator[Frame]:
    """Frames of any trajectory that MDAnalysis or ase can read.

    ``radii``: a number or an (N,) array (the usual case: trajectory formats do not store
    radii); ``None`` uses the file's radii (ase ``radius`` array, MDAnalysis ``radii``).
    ``engine``: ``"mdanalysis"``, ``"ase"``, or ``"auto"`` (ase for the formats it is the
    natural reader of, e.g. extxyz/xyz/traj/POSCAR/cif, else MDAnalysis, falling back to
    ase when MDAnalysis cannot open the file). ``format`` is passed to the library. The
    timestep of a frame is the file's step when it has one, else the frame index. Any
    failure raises :class:`InputError` naming the path.
    """
    p = os.fspath(path)
    if engine not in ("auto", "ase", "mdanalysis"):
        raise InputError(p, f"unknown engine {engine!r} (use 'auto', 'ase' or 'mdanalysis')")
    if not os.path.exists(p):
        raise InputError(p, "no such file")
    if os.path.isdir(p):
        raise InputError(p, "is a directory, not a file")
    u = None
    mda_error = None
    if engine == "auto":
        ext = (format or _ext(p)).lower()
        engine = "ase" if ext in _ASE_FORMATS else "mdanalysis"
        if engine == "mdanalysis":
            try:
                u = _mda_universe(p, format)
            except InputError as e:  # MDAnalysis cannot: let ase try
                engine, mda_error = "ase", e
    if engine == "mdanalysis":
        yield from _frames_mda(p, radii, format, u)
        return
    count = 0
    try:
        for frame in _frames_ase(p, radii, format):
            count += 1
            yield frame
    except InputError:
        if mda_error is not None and count == 0:
            raise mda_error from None  # neither can read it: MDAnalysis's reason is the one
        raise


def _frames_ase(p: str, radii, fmt) -> Iterator[Frame]:
    ase = _import_ase()
    k = 0
    try:
        it = ase.io.iread(p, index=":", format=fmt)
    except Exception as e:  # noqa: BLE001 - any reader failure is bad input
        raise InputError(p, f"ase cannot read this trajectory ({_short(e)})") from None
    while True:
        try:
            atoms = _quiet_next(it)
        except StopIteration:
            break
        except Exception as e:  # noqa: BLE001
            raise InputError(p, f"ase cannot read this trajectory ({_short(e)})",
                             f"frame {k}") from None
        step = atoms.info.get("timestep", k)
        try:
            step = int(step)
        except (TypeError, ValueError):
            step = k
        try:
            frame = from_ase(atoms, radii=radii, timestep=step, source=p)
        except InputError as e:
            raise InputError(p, e.message, f"frame {k}") from None
        yield frame
        k += 1
    if k == 0:
        raise InputError(p, "no frames in the trajectory")


def _frames_mda(p: str, radii, fmt, u=None) -> Iterator[Frame]:
    if u is None:
        u = _mda_universe(p, fmt)
    k = 0
    try:
        it = iter(u.trajectory)
    except Exception as e:  # noqa: BLE001
        raise InputError(p, f"MDAnalysis cannot read this trajectory ({_short(e)})") from None
    while True:
        try:
            _quiet_next(it)
        except StopIteration:
            break
        except Exception as e:  # noqa: BLE001
            raise InputError(p, f"cannot read trajectory frame ({_short(e)})",
                             f"frame {k}") from None
        try:
            frame = from_mdanalysis(u, radii=radii, source=p)
        except InputError as e:
            raise InputError(p, e.message, f"frame {k}") from None
        yield frame
        k += 1
    if k == 0:
        raise InputError(p, "no frames in the trajectory")
