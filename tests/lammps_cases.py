"""LAMMPS-generated packings with LAMMPS's own reference values.

Each ``run_*`` function runs one input template from ``data/inputs/`` in a given
directory (LAMMPS as a subprocess, argv list, ``-var`` for seed and output directory)
and returns a :class:`LammpsCase`: the paths of the dumps the product reads, and the
values LAMMPS itself computed for the same frames, parsed here with numpy only (this
module deliberately does not import ``jamanalysis``).

Files a case leaves in its directory
------------------------------------
``atoms.dump`` (``atoms.dump.gz`` for the frictionless case)
    ``dump custom``: ``id type radius mass x y z vx vy vz omegax omegay omegaz``
    (``xs ys zs`` instead of ``x y z`` for the frictionless case), ``%.17g``.
    Sorted by id only in the frictionless case.
``contacts.dump``
    ``dump local`` of ``c_plocal[1] c_plocal[2] c_pair[1] ... c_pair[6]`` where
    ``plocal = property/local patom1 patom2`` and
    ``pair = pair/local dist force p1 p2 p3 p4``, i.e. the 8 columns
    ``id1 id2 dist fn ft_x ft_y ft_z ft_mag``, ``%.17g``.  Rows are every pair within
    the pair style's cutoff (``2*max radius`` for granular styles), so non-touching rows
    (``dist >= Ri+Rj``, with zero forces) occur in the polydisperse cases.
``ref.dump``
    ``dump custom`` sorted by id: ``id c_contact c_r2 c_r3 c_r4`` (``c_r6`` as well in
    the frictionless case): ``compute contact/atom`` and
    ``compute rattlers/atom radius K 1000`` (1 = rattler).
``pressure.txt``
    The last frame's pressure tensors (xx yy zz xy xz yz, ``%.17g``)::

        step <timestep>
        virial <6 numbers>    compute pressure NULL virial
        ke <6 numbers>        compute pressure ktemp ke   (ktemp = compute temp)
        pair <6 numbers>      compute pressure NULL pair

    ``compute pressure NULL ke`` is rejected by LAMMPS ("requires temperature ID to
    include kinetic energy"), so the kinetic tensor comes from a plain ``compute temp``;
    the tensor components (sum m v_a v_b / V) do not depend on that compute's dof.
``log.lammps``
    The LAMMPS log.

Every dumped frame is written at the setup of a ``run 0`` (the dumps' interval is huge
during dynamics and set to 1 just for the ``run 0``): forces, virial, positions and
velocities of a frame are mutually consistent, and the shear history is not advanced.
"""

from __future__ import annotations

import gzip
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
INPUTS = ROOT / "data" / "inputs"


@dataclass
class LammpsCase:
    name: str
    mu: float
    atoms: Path
    contacts: Path
    log: Path
    frames: int
    reference: list[dict]
    pressure_virial: np.ndarray
    pressure_ke: np.ndarray
    pressure_pair: np.ndarray
    directory: Path | None = None
    reference_dump: Path | None = None
    pressure_file: Path | None = None
    pressure_step: int = -1
    seconds: float = 0.0
    variables: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- running


def run_lammps(lmp: list[str], script: Path, directory: Path, variables: dict) -> float:
    """Run ``lmp -in script -var k v ... -log log.lammps -screen none`` in ``directory``.

    Returns the wall time in seconds; raises RuntimeError with the log's tail on failure.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    argv = list(lmp) + ["-in", str(script)]
    for key, value in variables.items():
        argv += ["-var", str(key), str(value)]
    argv += ["-log", "log.lammps", "-screen", "none", "-nocite"]
    start = time.perf_counter()
    proc = subprocess.run(argv, cwd=directory, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        log = directory / "log.lammps"
        tail = log.read_text(errors="replace")[-3000:] if log.exists() else ""
        raise RuntimeError(
            f"LAMMPS failed (rc={proc.returncode}) for {script.name}:\n"
            f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}\n--- log tail ---\n{tail}"
        )
    return seconds


# --------------------------------------------------------------------------- parsing


def _open_text(path: Path):
    path = Path(path)
    if path.suffix == ".gz":
        return gzip.open(path, "rt")
    return open(path)


def read_dump_frames(path: Path) -> list[dict]:
    """Minimal reader of LAMMPS text dumps (custom or local, plain or .gz).

    Each frame: ``timestep``, ``n``, ``box_header`` (the words after BOX BOUNDS),
    ``bounds`` (3x2 or 3x3 array as written), ``columns`` (names) and ``data``
    (float64 array, n x ncols).
    """
    frames = []
    with _open_text(path) as fh:
        lines = fh.read().splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].startswith("ITEM: TIMESTEP"):
            i += 1
            continue
        timestep = int(lines[i + 1])
        assert lines[i + 2].startswith("ITEM: NUMBER OF")
        n = int(lines[i + 3])
        assert lines[i + 4].startswith("ITEM: BOX BOUNDS")
        box_header = lines[i + 4].split()[3:]
        bounds = np.array([[float(v) for v in lines[i + 5 + k].split()] for k in range(3)])
        head = lines[i + 8].split()
        assert head[:2] == ["ITEM:", "ATOMS"] or head[:2] == ["ITEM:", "ENTRIES"], head
        columns = head[2:]
        rows = lines[i + 9 : i + 9 + n]
        data = (
            np.array([[float(v) for v in r.split()] for r in rows], dtype=np.float64)
            if n
            else np.zeros((0, len(columns)))
        )
        frames.append(
            dict(timestep=timestep, n=n, box_header=box_header, bounds=bounds,
                 columns=columns, data=data)
        )
        i += 9 + n
    return frames


def box_matrix(frame: dict) -> tuple[np.ndarray, np.ndarray]:
    """(origin, H) of a dump frame; H's columns are the cell vectors a, b, c."""
    b = frame["bounds"]
    if b.shape[1] == 3:
        xy, xz, yz = b[0, 2], b[1, 2], b[2, 2]
    else:
        xy = xz = yz = 0.0
    xlo = b[0, 0] - min(0.0, xy, xz, xy + xz)
    xhi = b[0, 1] - max(0.0, xy, xz, xy + xz)
    ylo = b[1, 0] - min(0.0, yz)
    yhi = b[1, 1] - max(0.0, yz)
    zlo, zhi = b[2, 0], b[2, 1]
    h = np.array([[xhi - xlo, xy, xz], [0.0, yhi - ylo, yz], [0.0, 0.0, zhi - zlo]])
    return np.array([xlo, ylo, zlo]), h


def read_pressure_file(path: Path) -> dict:
    out = {}
    for line in Path(path).read_text().splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "step":
            out["step"] = int(words[1])
        else:
            out[words[0]] = np.array([float(v) for v in words[1:]], dtype=np.float64)
    return out


def read_reference(path: Path, ks: tuple[int, ...]) -> list[dict]:
    """Per-frame reference from ``ref.dump`` (id c_contact c_rK ...), sorted by id."""
    frames = []
    for fr in read_dump_frames(path):
        cols = fr["columns"]
        d = fr["data"]
        ids = d[:, cols.index("id")].astype(np.int64)
        order = np.argsort(ids, kind="stable")
        entry = dict(
            timestep=fr["timestep"],
            ids=ids[order],
            contact=np.rint(d[order, cols.index("c_contact")]).astype(np.int64),
            rattlers={k: d[order, cols.index(f"c_r{k}")] > 0.5 for k in ks},
        )
        frames.append(entry)
    return frames


def _finish(name: str, mu: float, directory: Path, atoms: str, ks: tuple[int, ...],
            seconds: float, variables: dict) -> LammpsCase:
    directory = Path(directory)
    reference = read_reference(directory / "ref.dump", ks)
    pressure = read_pressure_file(directory / "pressure.txt")
    return LammpsCase(
        name=name,
        mu=mu,
        atoms=directory / atoms,
        contacts=directory / "contacts.dump",
        log=directory / "log.lammps",
        frames=len(reference),
        reference=reference,
        pressure_virial=pressure["virial"],
        pressure_ke=pressure["ke"],
        pressure_pair=pressure["pair"],
        directory=directory,
        reference_dump=directory / "ref.dump",
        pressure_file=directory / "pressure.txt",
        pressure_step=pressure["step"],
        seconds=seconds,
        variables=dict(variables),
    )


# --------------------------------------------------------------------------- cases


def run_triclinic(lmp: list[str], directory: Path, seed: int = 4711) -> LammpsCase:
    """Polydisperse (d in [0.8, 1.2]) frictional (mu = 0.5) packing, N = 300, jammed
    under fix nph/sphere tri at P = 1e-3 in a tilted cell (xy, xz, yz = 0.2, 0.1, -0.1
    times L at the start, kept by the barostat), then small random velocities and two
    frames 50 steps apart.  Atom dump not sorted."""
    mu = 0.5
    variables = dict(seed=seed, mu=mu)
    seconds = run_lammps(lmp, INPUTS / "triclinic.in", directory, variables)
    return _finish("triclinic", mu, directory, "atoms.dump", (2, 3, 4), seconds, variables)


def run_frictionless_gz(lmp: list[str], directory: Path, seed: int = 2024) -> LammpsCase:
    """Frictionless monodisperse packing near jamming, several frames, gzip atom dump
    with scaled coordinates, orthogonal box, rattlers for K = 2, 3, 4, 6."""
    mu = 0.0
    variables = dict(seed=seed)
    seconds = run_lammps(lmp, INPUTS / "frictionless_gz.in", directory, variables)
    return _finish("frictionless_gz", mu, directory, "atoms.dump.gz", (2, 3, 4, 6),
                   seconds, variables)


def run_bed(lmp: list[str], directory: Path, seed: int = 99) -> LammpsCase:
    """Gravity-poured frictional (mu = 0.3) bed on fix wall/gran at z = 0, boundary
    p p fm.  Compare ``pressure_pair`` (the wall's forces are not pair contacts)."""
    mu = 0.3
    variables = dict(seed=seed, mu=mu)
    seconds = run_lammps(lmp, INPUTS / "bed.in", directory, variables)
    return _finish("bed", mu, directory, "atoms.dump", (2, 3, 4), seconds, variables)
