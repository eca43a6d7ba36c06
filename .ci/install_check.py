"""A non-editable install, checked from outside the repository.

Run by ``.ci/install-check`` with the Python of a fresh venv that holds the package (built
from the repository, not editable) and the unrelated PyPI distribution ``backends``. Checks
that every package imports from that venv's site-packages (never from the checkout), that
the project installs no top-level ``backends`` package, and that a short run through each
backend of the entry-point registry works and gives a packing ``analyze`` reads.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import importlib.util
import json
import subprocess
import sys
import sysconfig
from pathlib import Path

REPO = Path(sys.argv[1]).resolve()
SITE = Path(sysconfig.get_paths()["purelib"]).resolve()
JAM = Path(sys.executable).with_name("jamanalyze")


def say(msg):
    print(f"install-check: {msg}", flush=True)


def check(cond, msg):
    if not cond:
        say(f"FAILED: {msg}")
        sys.exit(1)


assert Path.cwd().resolve() != REPO and REPO not in Path.cwd().resolve().parents
for name in ("jamanalysis", "jamanalysis._native", "jamanalysis.io", "jamanalysis.backends", "jamanalysis.backends.base",
             "jamanalysis.backends.lammps", "jamanalysis.backends.liggghts",
             "jamanalysis.backends.reference.backend", "jamanalysis.runs.runner", "jamanalysis.runs.sweep",
             "jamanalysis.report", "jamanalysis.cli"):
    path = Path(importlib.import_module(name).__file__).resolve()
    check(SITE in path.parents, f"{name} imports from {path}, not from {SITE}")
    check(REPO not in path.parents, f"{name} imports from the checkout ({path})")
say(f"every package imports from {SITE}")

# the unrelated distribution is installed beside us, and untouched
dist = md.distribution("backends")
theirs = {f.parts[0] for f in dist.files if not f.parts[0].endswith(".dist-info")}
ours = {f.parts[0] for f in md.distribution("jamanalysis").files}
check(not theirs & ours, f"jamanalysis and backends {dist.version} share top-level names {theirs & ours}")
check(all((SITE / t).exists() for t in theirs), "files of the backends distribution are missing")
spec = importlib.util.find_spec("backends")
check(spec is None or SITE / "jamanalysis" not in Path(spec.origin or "").parents,
      f"a top-level 'backends' resolves to jamanalysis's files ({spec and spec.origin})")
check("backends" not in ours, "jamanalysis installs a top-level 'backends'")
say(f"backends {dist.version} installed beside (top-level {sorted(theirs)}); no top-level 'backends' of ours")

# every registered backend runs a short protocol
names = sorted(ep.name for ep in md.entry_points(group="jamanalysis.backends"))
check(names == ["lammps", "liggghts", "reference"], f"registered backends: {names}")
for name in names:
    ep = next(ep for ep in md.entry_points(group="jamanalysis.backends") if ep.name == name)
    mod = Path(importlib.import_module(ep.module).__file__).resolve()
    check(SITE in mod.parents, f"backend {name} loads from {mod}")
    out = Path(f"run-{name}")
    caps = ep.load().capabilities  # ask the backend what it can do
    stress = "i" if "stress-i" in caps else "iii"
    drag = "0.1" if "drag" in caps else "0"
    cmd = [str(JAM), "run", "--backend", name, "--method", "I", "--n", "40", "--mu", "0.2",
           "--pressure", "1e-1", "--drag", drag, "--stress", stress, "--seed", "1", "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    check(p.returncode == 0, f"{' '.join(cmd)} exited {p.returncode}: {p.stderr.strip().splitlines()[-3:]}")
    summary = json.loads((out / "summary.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    check(manifest["backend"]["name"] == name, f"manifest names backend {manifest['backend']['name']}")
    a = subprocess.run([str(JAM), "analyze", str(out / "final" / "atoms.dump"), "--contacts",
                        str(out / "final" / "contacts.dump"), "--mu", "0.2", "--json", "-"],
                       capture_output=True, text=True, timeout=300)
    check(a.returncode == 0, f"analyze of the {name} packing exited {a.returncode}: {a.stderr.strip()}")
    rec = json.loads(a.stdout)
    check(abs(rec["phi_all"] - summary["phi_all"]) < 1e-12, f"{name}: analyze and summary disagree on phi_all")
    say(f"{name}: method I, N = 40, P = 0.1 (case {stress}): jammed={summary['jammed']} "
        f"phi_all={summary['phi_all']:.4f} Z_all={summary['Z_all']:.3f}")
for scale in ("tiny", "small", "paper"):  # the presets ship with the package
    p = subprocess.run([str(JAM), "paper", "--scale", scale, "--dry-run"], capture_output=True, text=True, timeout=300)
    check(p.returncode == 0 and "estimated cost:" in p.stdout, f"paper --scale {scale} --dry-run: {p.stderr.strip()}")
    say(f"paper {scale}: " + next(line for line in p.stdout.splitlines() if "runs from" in line))
say("ok")
