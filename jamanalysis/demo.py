"""``jamanalyze demo``: analyse the shipped example packing and write a small report.

Writes ``analysis.json`` (the ``analyze`` record), ``particles.csv`` (id, z, rattler),
``mobilization.csv`` (the histogram) and ``thermo.csv`` (the thermo of every run of the
example's LAMMPS log) to the output directory, each atomically.
"""

from __future__ import annotations

import io
import sys
import warnings
from pathlib import Path

from ._util import atomic_write_text, dumps_json
from .errors import InputError

EXAMPLE = Path(__file__).resolve().parent.parent / "data" / "example"


def run_demo(out: Path, example: Path = EXAMPLE) -> int:
    from .analysis import Packing
    from .io.thermo import read_log
    from .pipeline import iter_frames

    atoms, contacts, log = example / "atoms.dump", example / "contacts.dump", example / "log.lammps"
    for p in (atoms, contacts, log):
        if not p.exists():
            raise InputError(p, "example file is missing (run from a checkout of the repository)")
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    print(f"jamanalyze demo: analysing {atoms.name} + {contacts.name} (mu = 0.2)", file=sys.stderr)
    frame, c = next(iter_frames(atoms, contacts))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = Packing(mu=0.2).compute(frame, c)
    rec = p.record
    atomic_write_text(out / "analysis.json", dumps_json(rec))
    buf = io.StringIO()
    buf.write("id,z,rattler\n")
    for pid, z, r in zip(frame.ids.tolist(), p.z.tolist(), p.rattler.tolist()):
        buf.write(f"{pid},{z},{int(r)}\n")
    atomic_write_text(out / "particles.csv", buf.getvalue())
    if rec["mobilization"] is not None:
        m = rec["mobilization"]
        rows = ["xi_lo,xi_hi,p"] + [f"{lo!r},{hi!r},{pp!r}" for lo, hi, pp in zip(m["edges"][:-1], m["edges"][1:], m["p"])]
        atomic_write_text(out / "mobilization.csv", "\n".join(rows) + "\n")
    runs = read_log(log)
    frames = []
    for r in runs:
        df = r.data.copy()
        df.insert(0, "run", r.index)
        frames.append(df)
    import pandas as pd
    atomic_write_text(out / "thermo.csv", pd.concat(frames, ignore_index=True).to_csv(index=False, float_format="%.17g"))
    from .cli import format_table
    sys.stdout.write(format_table([rec]))
    for note in rec["notes"]:
        print(f"jamanalyze demo: note: {note}", file=sys.stderr)
    print(f"jamanalyze demo: wrote {', '.join(sorted(q.name for q in out.iterdir()))} to {out}/", file=sys.stderr)
    return 0
