"""Benchmark: `jamanalyze analyze` against the text-parsing floor, side by side.

Workload: a 409,600-particle frame with ~1.2 M contacts (LAMMPS `replicate 8 8 8` of a
jammed 800-particle packing, %.17g dumps; made by bench/make_bench_data.py).

Baselines, measured in the same run, each in a fresh Python process:
* with contacts: a process that imports pandas and parses both files with
  `pandas.read_csv` (the floor set by text parsing);
* without contacts: the same for the atom file alone.

Targets: with contacts ≤ 2.0× its baseline, without ≤ 3.0×; peak memory ≤ 1.5 GiB.
Usage: python bench/bench_analyze.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"

_MEASURE = r"""
import resource, subprocess, sys, time
t = time.perf_counter()
r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL)
dt = time.perf_counter() - t
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
print(dt, ru.ru_maxrss, r.returncode, ru.ru_utime + ru.ru_stime)
"""

_BASELINE = r"""
import sys
import pandas as pd
for path in sys.argv[1:]:
    with open(path) as f:
        head = [next(f) for _ in range(9)]
    pd.read_csv(path, sep=r"\s+", skiprows=9, header=None, names=head[8].split()[2:])
"""


def measure(argv: list[str]) -> tuple[float, float, float]:
    """Wall seconds, peak RSS (MiB) and CPU seconds (user + system) of one fresh process."""
    r = subprocess.run([sys.executable, "-c", _MEASURE, *argv], capture_output=True, text=True, check=True)
    dt, rss_kib, code, cpu = r.stdout.split()
    if int(code) != 0:
        raise SystemExit(f"command failed: {' '.join(argv)}")
    return float(dt), int(rss_kib) / 1024.0, float(cpu)


def best(argv, repeat):
    runs = [measure(argv) for _ in range(repeat)]
    return min(t for t, _ in runs), max(m for _, m in runs), runs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    atoms, contacts = OUT / "atoms.dump", OUT / "contacts.dump"
    if not (atoms.exists() and contacts.exists()):
        subprocess.run([sys.executable, str(HERE / "make_bench_data.py")], check=True)
    jam = [str(Path(sys.executable).parent / "jamanalyze")]
    res_json = OUT / "bench-result.json"
    cases = {
        "baseline: pandas parses atoms + contacts": [sys.executable, "-c", _BASELINE, str(atoms), str(contacts)],
        "jamanalyze analyze --contacts": [*jam, "analyze", str(atoms), "--contacts", str(contacts), "--mu", "0.2",
                                          "--json", str(res_json)],
        "baseline: pandas parses atoms": [sys.executable, "-c", _BASELINE, str(atoms)],
        "jamanalyze analyze (contacts from positions)": [*jam, "analyze", str(atoms), "--mu", "0.2",
                                                         "--json", str(OUT / "bench-result-pos.json")],
    }
    print(f"files: atoms {atoms.stat().st_size / 2**20:.0f} MiB, contacts {contacts.stat().st_size / 2**20:.0f} MiB; "
          f"best of {args.repeat}, interleaved", flush=True)
    results = {name: [] for name in cases}
    for _ in range(args.repeat):  # interleave so that drifts in machine load hit all alike
        for name, argv in cases.items():
            results[name].append(measure(argv))
    summary = {}
    for name, runs in results.items():
        t = min(r[0] for r in runs)
        m = max(r[1] for r in runs)
        c = min(r[2] for r in runs)
        summary[name] = (t, m, c)
        print(f"{name:<48} wall {t:6.2f} s   cpu {c:6.2f} s   peak {m:6.0f} MiB")
    rec = json.loads(res_json.read_text())
    print(f"packing: N = {rec['n_particles']}, contacts = {rec['n_contacts']}, phi = {rec['phi']}, Z = {rec['Z']}")
    r1 = summary["jamanalyze analyze --contacts"][0] / summary["baseline: pandas parses atoms + contacts"][0]
    r2 = summary["jamanalyze analyze (contacts from positions)"][0] / summary["baseline: pandas parses atoms"][0]
    mem = max(summary["jamanalyze analyze --contacts"][1], summary["jamanalyze analyze (contacts from positions)"][1])
    c1 = summary["jamanalyze analyze --contacts"][2] / summary["baseline: pandas parses atoms + contacts"][2]
    c2 = summary["jamanalyze analyze (contacts from positions)"][2] / summary["baseline: pandas parses atoms"][2]
    print(f"ratio with contacts:    {r1:.2f}x wall, {c1:.2f}x cpu  (target <= 2.0x)")
    print(f"ratio from positions:   {r2:.2f}x wall, {c2:.2f}x cpu  (target <= 3.0x)")
    print(f"peak memory:            {mem / 1024:.2f} GiB (target <= 1.5 GiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
