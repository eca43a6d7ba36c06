"""Benchmark: `jamanalyze analyze` against its baselines, side by side in the same run.

Workloads (made by bench/make_bench_data.py with LAMMPS, %.17g dumps):

* narrow: a 409,600-particle frame (`replicate 8 8 8` of a jammed 800-particle packing,
  triclinic cell) with the 13 columns ``id type radius mass x y z vx vy vz omegax omegay
  omegaz``, and its contact dump (8 columns, ~1.0 M rows);
* wide: the same frame with the 16 columns ``id type x y z radius mass vx vy vz omegax
  omegay omegaz fx fy fz``, plain and gzip (``gzip -6``, made here);
* trajectory: 30 frames of 25,600 particles (wide columns), plain text;
* dense: another packing (P = 1e-2) replicated to 409,600 particles, Z_all = 5.7, wide
  columns, with its contact dump.

The package's modules are byte-compiled first (``compileall``), as an install from a wheel
leaves them; the commands then run as a user's would on a second call.

Baselines, each a whole fresh process, measured interleaved with the commands they judge:

* text-parsing floor: a process that imports pandas and parses the file(s) with
  `pandas.read_csv` (every column);
* OVITO (optional: the `ovito` module, when importable): `import_file` and
  `CoordinationAnalysisModifier(cutoff=1.0)`, the whole process;
* gzip: the plain command's time plus `gzip -dc FILE > /dev/null`;
* trajectory: `--jobs 1` against `--jobs 2`.

Targets: wide with contacts <= 2.0x the floor of both files; wide from positions <= 3.0x
the floor of the atom file and <= 1.0x OVITO; gzip <= 1.2x; --jobs 2 >= 1.6x --jobs 1 on
an idle 2-core machine; peak memory <= 1.5 GiB. The load average is printed before and
after: on a loaded machine single timings are not comparable between runs, the ratios of
one run are (each the ratio of medians of interleaved repeats).

Usage: python bench/bench_analyze.py [--repeat 5] [--only narrow,wide,gz,ovito,traj,dense]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"

_MEASURE = r"""
import resource, subprocess, sys, time
out = open(sys.argv[1], "wb") if sys.argv[1] != "-" else subprocess.DEVNULL
t = time.perf_counter()
r = subprocess.run(sys.argv[2:], stdout=out, stderr=subprocess.DEVNULL)
dt = time.perf_counter() - t
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
print(dt, ru.ru_maxrss, r.returncode, ru.ru_utime + ru.ru_stime)
"""

_FLOOR = r"""
import sys
import pandas as pd
for path in sys.argv[1:]:
    with open(path) as f:
        head = [next(f) for _ in range(9)]
    pd.read_csv(path, sep=r"\s+", skiprows=9, header=None, names=head[8].split()[2:])
"""

_OVITO = r"""
import sys
from ovito.io import import_file
from ovito.modifiers import CoordinationAnalysisModifier
pipe = import_file(sys.argv[1])
pipe.modifiers.append(CoordinationAnalysisModifier(cutoff=1.0))
data = pipe.compute()
z = data.particles["Coordination"][...]
print(z.mean())
"""


def measure(argv: list[str], stdout: str = "-") -> tuple[float, float, float]:
    """Wall seconds, peak RSS (MiB) and CPU seconds (user + system) of one fresh process."""
    r = subprocess.run([sys.executable, "-c", _MEASURE, stdout, *argv], capture_output=True, text=True, check=True)
    dt, rss_kib, code, cpu = r.stdout.split()
    if int(code) != 0:
        raise SystemExit(f"command failed: {' '.join(argv)}")
    return float(dt), int(rss_kib) / 1024.0, float(cpu)


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def have_ovito() -> bool:
    r = subprocess.run([sys.executable, "-c", "import ovito"], capture_output=True)
    return r.returncode == 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", default="narrow,wide,gz,ovito,traj,dense",
                    help="comma-separated workloads (default all)")
    args = ap.parse_args()
    only = set(args.only.split(","))
    subprocess.run([sys.executable, str(HERE / "make_bench_data.py")], check=True, stdout=subprocess.DEVNULL)
    # byte-compiled modules, as a wheel install leaves them (PYTHONDONTWRITEBYTECODE would
    # otherwise make every command compile the package's sources again)
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(HERE.parent / "jamanalysis"),
                    str(HERE.parent / "backends")], check=True)
    atoms, contacts, wide, traj = (OUT / n for n in ("atoms.dump", "contacts.dump", "wide_atoms.dump", "traj.dump"))
    wide_gz = OUT / "wide_atoms.dump.gz"
    if "gz" in only and not wide_gz.exists():
        with open(wide_gz, "wb") as fh:
            subprocess.run(["gzip", "-6", "-c", str(wide)], stdout=fh, check=True)
    jam = [str(Path(sys.executable).parent / "jamanalyze"), "analyze"]
    py = [sys.executable, "-c"]
    cases: dict[str, list[str]] = {}
    if "narrow" in only:
        cases.update({
            "narrow: floor, atoms + contacts": [*py, _FLOOR, str(atoms), str(contacts)],
            "narrow: analyze --contacts": [*jam, str(atoms), "--contacts", str(contacts), "--mu", "0.2",
                                           "--json", str(OUT / "r-narrow-c.json")],
            "narrow: floor, atoms": [*py, _FLOOR, str(atoms)],
            "narrow: analyze (positions)": [*jam, str(atoms), "--mu", "0.2", "--json", str(OUT / "r-narrow-p.json")],
        })
    if only & {"wide", "gz", "ovito"}:
        cases.update({
            "wide: floor, atoms + contacts": [*py, _FLOOR, str(wide), str(contacts)],
            "wide: analyze --contacts": [*jam, str(wide), "--contacts", str(contacts), "--mu", "0.2",
                                         "--json", str(OUT / "r-wide-c.json")],
            "wide: floor, atoms": [*py, _FLOOR, str(wide)],
            "wide: analyze (positions)": [*jam, str(wide), "--mu", "0.2", "--json", str(OUT / "r-wide-p.json")],
        })
    if "gz" in only:
        cases.update({
            "wide.gz: analyze (positions)": [*jam, str(wide_gz), "--mu", "0.2", "--json", str(OUT / "r-gz.json")],
            "wide.gz: gzip -dc": ["gzip", "-dc", str(wide_gz)],
        })
    ovito = "ovito" in only and have_ovito()
    if "ovito" in only and not ovito:
        print("OVITO baseline skipped: the ovito module does not import here (pip install ovito)")
    if ovito:
        cases["wide: OVITO coordination (cutoff 1.0)"] = [*py, _OVITO, str(wide)]
    dense, dense_c = OUT / "dense" / "wide_atoms.dump", OUT / "dense" / "contacts.dump"
    if "dense" in only:
        cases.update({
            "dense: floor, atoms + contacts": [*py, _FLOOR, str(dense), str(dense_c)],
            "dense: analyze --contacts": [*jam, str(dense), "--contacts", str(dense_c), "--mu", "0.2",
                                          "--json", str(OUT / "r-dense-c.json")],
            "dense: floor, atoms": [*py, _FLOOR, str(dense)],
            "dense: analyze (positions)": [*jam, str(dense), "--mu", "0.2", "--json", str(OUT / "r-dense-p.json")],
        })
        if ovito:
            cases["dense: OVITO coordination (cutoff 1.0)"] = [*py, _OVITO, str(dense)]
    if "traj" in only:
        for jobs in ("1", "2"):
            cases[f"trajectory: analyze --frame all --jobs {jobs}"] = [
                *jam, str(traj), "--frame", "all", "--mu", "0.2", "--jobs", jobs, "--json",
                str(OUT / f"r-traj-{jobs}.json")]
    sizes = {str(p.relative_to(OUT)): p.stat().st_size / 2**20
             for p in (atoms, contacts, wide, traj, wide_gz, dense, dense_c) if p.exists()}
    print("files (MiB): " + ", ".join(f"{k} {v:.0f}" for k, v in sizes.items()))
    print(f"load average before: {load()}  (2-core machine; {args.repeat} repeats, interleaved; medians)",
          flush=True)
    results: dict[str, list] = {name: [] for name in cases}
    for _ in range(args.repeat):  # interleave so that drifts in machine load hit all alike
        for name, argv in cases.items():
            results[name].append(measure(argv))
    print(f"load average after:  {load()}")
    med = {}
    for name, runs in results.items():
        t = statistics.median(r[0] for r in runs)
        c = statistics.median(r[2] for r in runs)
        m = max(r[1] for r in runs)
        med[name] = (t, m, c)
        print(f"{name:<48} wall {t:6.2f} s  (min {min(r[0] for r in runs):5.2f})  cpu {c:6.2f} s  "
              f"peak {m:6.0f} MiB")

    def ratio(a, b, k=0):
        return med[a][k] / med[b][k]

    summary = {"load_before_after": load(), "medians": med, "ratios": {}}
    lines = []
    for tag in ("narrow", "wide", "dense"):
        if f"{tag}: analyze --contacts" in med:
            r = ratio(f"{tag}: analyze --contacts", f"{tag}: floor, atoms + contacts")
            rc = ratio(f"{tag}: analyze --contacts", f"{tag}: floor, atoms + contacts", 2)
            lines.append((f"{tag} with contacts / floor", r, rc, "<= 2.0"))
            r = ratio(f"{tag}: analyze (positions)", f"{tag}: floor, atoms")
            rc = ratio(f"{tag}: analyze (positions)", f"{tag}: floor, atoms", 2)
            lines.append((f"{tag} from positions / floor", r, rc, "<= 3.0"))
    def paired(a, b):
        """Median over the repeats of each repeat's own ratio (the two ran back to back)."""
        return statistics.median(x[0] / y[0] for x, y in zip(results[a], results[b]))

    for tag in ("wide", "dense"):
        if f"{tag}: OVITO coordination (cutoff 1.0)" in med:
            print(f"{tag} from positions / OVITO, median of paired runs: "
                  f"{paired(f'{tag}: analyze (positions)', f'{tag}: OVITO coordination (cutoff 1.0)'):.2f}x")
            lines.append((f"{tag} from positions / OVITO", ratio(f"{tag}: analyze (positions)",
                                                                 f"{tag}: OVITO coordination (cutoff 1.0)"),
                          ratio(f"{tag}: analyze (positions)", f"{tag}: OVITO coordination (cutoff 1.0)", 2),
                          "<= 1.0"))
    if "wide.gz: analyze (positions)" in med:
        base = med["wide: analyze (positions)"][0] + med["wide.gz: gzip -dc"][0]
        base_c = med["wide: analyze (positions)"][2] + med["wide.gz: gzip -dc"][2]
        lines.append(("gz / (plain + gzip -dc)", med["wide.gz: analyze (positions)"][0] / base,
                      med["wide.gz: analyze (positions)"][2] / base_c, "<= 1.2"))
    if "trajectory: analyze --frame all --jobs 1" in med:
        lines.append(("trajectory speed-up --jobs 2 vs 1",
                      ratio("trajectory: analyze --frame all --jobs 1", "trajectory: analyze --frame all --jobs 2"),
                      ratio("trajectory: analyze --frame all --jobs 1", "trajectory: analyze --frame all --jobs 2", 2),
                      ">= 1.6 (idle)"))
        same = (OUT / "r-traj-1.json").read_bytes() == (OUT / "r-traj-2.json").read_bytes()
        print(f"trajectory JSON of --jobs 1 and --jobs 2 byte-identical: {same}")
    for name, r, rc, target in lines:
        print(f"{name:<40} {r:5.2f}x wall  {rc:5.2f}x cpu   (target {target})")
        summary["ratios"][name] = {"wall": r, "cpu": rc, "target": target}
    jam_peak = max(v[1] for k, v in med.items() if "analyze" in k)
    summary["peak_analyze_gib"] = jam_peak / 1024
    print(f"peak memory of analyze: {jam_peak / 1024:.2f} GiB (target <= 1.5 GiB)")
    for rec_name in ("r-wide-c.json", "r-wide-p.json", "r-dense-c.json", "r-dense-p.json"):
        p = OUT / rec_name
        if p.exists():
            rec = json.loads(p.read_text())
            print(f"{rec_name}: N = {rec['n_particles']}, contacts = {rec['n_contacts']}, Z_all = {rec['Z_all']}, "
                  f"precision = {rec.get('precision')}")
    (OUT / "bench-analyze.json").write_text(json.dumps(summary, indent=1))
    if shutil.which("nproc"):
        print("cores:", subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
