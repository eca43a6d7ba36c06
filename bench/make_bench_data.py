#!/usr/bin/env python3
"""Generate the benchmark dumps of bench/bench_analyze.py in bench/out/.

One LAMMPS run (input: data/inputs/bench_packing.in, with two additions made here) writes
every workload:

* a jammed 800-particle frictional packing (mu = 0.2, P = 1e-3) is made, then
  ``replicate 8 8 8`` (409,600 particles, triclinic cell) and a ``run 0`` writes, at
  %.17g:

  - ``atoms.dump``: the input's own 13 columns ``id type radius mass x y z vx vy vz
    omegax omegay omegaz``;
  - ``wide_atoms.dump``: the same frame with the 16 columns a user's dump often has,
    ``id type x y z radius mass vx vy vz omegax omegay omegaz fx fy fz`` (added here);
  - ``contacts.dump``: ``dump local`` of ``id1 id2 dist fn ft_x ft_y ft_z ft_mag``;

* the jammed 800-particle state, ``replicate 4 4 2`` (25,600 particles) with small random
  velocities, 580 steps of ``nve/sphere`` dumped every 20 steps: ``traj.dump``, a
  30-frame plain-text trajectory with the wide columns (added here).

A second run of the same input at P = 1e-2 (another seed, no trajectory) writes the
denser workload in bench/out/dense/: ``wide_atoms.dump`` (16 columns) and ``contacts.dump``
of 409,600 particles at Z_all = 5.7 (a frame of the coordination users' dumps of
frictional packings at moderate pressure have).

Runs, in bench/out/::

    lmp -in bench_all.in -log log.lammps -screen none -nocite

where ``bench_all.in`` is data/inputs/bench_packing.in with a wide dump beside its atom
dump, a ``write_data`` of the jammed state before the replication, and the trajectory
appended. Skipped when every dump already exists (``--force`` regenerates). Prints the
files' sizes and row counts. LAMMPS is $LAMMPS_COMMAND, else ``lmp`` beside this Python,
else ``lmp`` on PATH.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"
INPUT = HERE.parent / "data" / "inputs" / "bench_packing.in"
FILES = ("atoms.dump", "contacts.dump", "wide_atoms.dump", "traj.dump", "dense/wide_atoms.dump",
         "dense/contacts.dump")
DENSE_VARS = ["-var", "P", "1e-2", "-var", "seed", "4242", "-var", "outdir", "dense"]
WIDE_COLUMNS = "id type x y z radius mass vx vy vz omegax omegay omegaz fx fy fz"
TRAJ_FRAMES = 30
TRAJ_EVERY = 20

_WIDE_DUMP = f"""\
dump            wide all custom 1 ${{outdir}}/wide_atoms.dump {WIDE_COLUMNS}
dump_modify     wide format float %.17g
"""

_SAVE = "write_data      ${outdir}/jammed800.data nocoeff\n"

_TRAJECTORY = f"""
# trajectory workload: the jammed 800-particle state, replicate 4 4 2 = 25,600 particles,
# small random velocities, {TRAJ_FRAMES} frames {TRAJ_EVERY} steps apart
clear
units           lj
dimension       3
boundary        p p p
atom_style      sphere
atom_modify     map array
newton          on
comm_modify     vel yes
read_data       ${{outdir}}/jammed800.data
replicate       4 4 2
pair_style      gran/hooke/history 1.0 1.0 0.5 0.5 ${{mu}} 1
pair_coeff      * *
neighbor        0.3 bin
neigh_modify    delay 0 every 1 check yes
timestep        0.02
velocity        all create 1e-8 ${{seed}} mom yes rot no dist gaussian
fix             nve all nve/sphere
dump            traj all custom {TRAJ_EVERY} ${{outdir}}/traj.dump {WIDE_COLUMNS}
dump_modify     traj format float %.17g
run             {TRAJ_EVERY * (TRAJ_FRAMES - 1)}
"""


def bench_input(text: str, trajectory: bool = True) -> str:
    """bench_packing.in with the wide dump, the saved jammed state and the trajectory."""
    lines = text.splitlines(keepends=True)
    fmt = [k for k, ln in enumerate(lines) if re.match(r"dump_modify\s+atoms\s+format", ln)]
    rep = [k for k, ln in enumerate(lines) if re.match(r"pair_style\s+none", ln)]
    if len(fmt) != 1 or len(rep) != 1:
        sys.exit(f"{INPUT}: expected one 'dump_modify atoms format' and one 'pair_style none' line")
    lines.insert(fmt[0] + 1, _WIDE_DUMP)
    lines.insert(rep[0], _SAVE)
    return "".join(lines) + (_TRAJECTORY if trajectory else "")


def find_lmp() -> list[str]:
    """LAMMPS as the project's LAMMPS backend finds it (``$LAMMPS_COMMAND``, the wheel's
    ``lmp`` beside this Python, or ``lmp`` on PATH)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from jamanalysis.backends.lammps import LammpsProfile

    cmd = LammpsProfile().lmp()
    if cmd is None:
        sys.exit("LAMMPS not found: install the lammps wheel or set LAMMPS_COMMAND")
    return cmd


def header_counts(path: Path) -> tuple[int, int]:
    """(frames, rows of the first frame): the counts after ITEM: NUMBER OF ... lines."""
    frames, first = 0, None
    with open(path, "rb") as fh:
        for line in fh:
            if line.startswith(b"ITEM: NUMBER OF"):
                n = int(next(fh))
                frames += 1
                first = n if first is None else first
    if first is None:
        raise ValueError(f"{path}: no ITEM: NUMBER OF line")
    return frames, first


def report() -> None:
    for name in FILES:
        path = OUT / name
        frames, rows = header_counts(path)
        print(f"{path.relative_to(HERE.parent)}: {path.stat().st_size / 2**20:.1f} MiB, "
              f"{frames} frame(s) of {rows:,} rows")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="regenerate even if present")
    args = parser.parse_args()
    if not args.force and all((OUT / name).is_file() for name in FILES):
        print("bench data already present (use --force to regenerate)")
        report()
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    lmp = find_lmp()
    if args.force or not all((OUT / name).is_file() for name in FILES[:4]):
        (OUT / "bench_all.in").write_text(bench_input(INPUT.read_text()))
        cmd = lmp + ["-in", "bench_all.in", "-log", "log.lammps", "-screen", "none", "-nocite"]
        start = time.perf_counter()
        subprocess.run(cmd, cwd=OUT, check=True)
        print(f"LAMMPS took {time.perf_counter() - start:.1f} s")
    if args.force or not all((OUT / name).is_file() for name in FILES[4:]):
        (OUT / "dense").mkdir(exist_ok=True)
        (OUT / "bench_dense.in").write_text(bench_input(INPUT.read_text(), trajectory=False))
        cmd = lmp + ["-in", "bench_dense.in", "-log", "dense/log.lammps", "-screen", "none", "-nocite", *DENSE_VARS]
        start = time.perf_counter()
        subprocess.run(cmd, cwd=OUT, check=True)
        print(f"LAMMPS (dense) took {time.perf_counter() - start:.1f} s")
    report()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
