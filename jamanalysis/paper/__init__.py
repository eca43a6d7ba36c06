"""``jamanalyze paper``: the paper's Figs. 2–8 as one resumable sweep, its figures and its
claims judged from the runs.

A *preset* is a sweep file of ``[[block]]`` tables shipped with the package
(``jamanalysis/paper/presets/{tiny,small,paper}.toml``; :func:`preset_path`), one block (or
several, ``figX-...``) per figure. :func:`run_paper` runs it with
:func:`jamanalysis.runs.sweep.run_sweep` (a rerun continues it) and then
:func:`write_paper` reads the sweep's runs (the report's loader, under the chosen rattler
rule), draws the figures (:mod:`.figures`), judges the claims (:mod:`.claims`) and writes,
into the sweep directory:

``report.html``
    claims table, figures (captions name the paper's figure), runs per block, packings;
``claims.json``
    ``[{id, claim, figure, verdict, rule, quantity, evidence}]``;
``paper.json``
    every number of the page;
``figures/``
    ``fig2.png`` … (and ``.svg``);

beside the sweep's own ``results.csv``, ``ensemble.csv`` (every swept parameter a column)
and ``sweep.json``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from jamanalysis import __version__
from jamanalysis._util import _umask, atomic_write_text, clean_json, dumps_json
from jamanalysis.errors import InputError

__all__ = ["SCALES", "DEFAULT_RATTLERS", "preset_path", "load_preset", "run_paper", "write_paper", "GENERATOR"]

SCALES = ("tiny", "small", "paper")
#: The rattler rule the presets set for their runs (``rattlers`` in their ``[run]`` table; see
#: docs/validation.md: the rule the measured rattler fractions support, where ``kcore``
#: removes every particle at P <= 1e-3 for mu = 0.2).
DEFAULT_RATTLERS = "backbone"
GENERATOR = "jamanalyze paper"


def preset_path(scale: str) -> Path:
    """The shipped sweep file of ``scale`` (one of :data:`SCALES`)."""
    if scale not in SCALES:
        raise InputError(None, f"unknown scale {scale!r} (choose from {', '.join(SCALES)})")
    return Path(__file__).with_name("presets") / f"{scale}.toml"


def load_preset(scale: str | None = None, preset: str | os.PathLike | None = None):
    """The runs of a scale's preset, or of a preset file (a sweep file of ``[[block]]`` tables)."""
    from jamanalysis.runs.sweep import load_sweep

    path = Path(preset) if preset is not None else preset_path(scale or "tiny")
    runs = load_sweep(path)
    if not any(r.blocks for r in runs):
        raise InputError(path, "a paper preset needs [[block]] tables named figX or figX-... (e.g. fig3A)")
    return runs, path


def run_paper(runs, out: str | os.PathLike, *, source: str, workers: int = 1, executor: str = "local",
              scheduler: str | None = None, rattlers: str | None = None, figures=None,
              progress=lambda m: None) -> dict:
    """Run (or continue) the preset's sweep in ``out``, then :func:`write_paper`. Returns the
    sweep's result (``failed``: runs that failed; the page is written from the others)."""
    from jamanalysis.runs.sweep import run_sweep

    result = run_sweep(runs, out, executor=executor, workers=workers, scheduler=scheduler, progress=progress,
                       source=source)
    write_paper(out, runs=runs, rattlers=rattlers, figures=figures, progress=progress)
    return result


def _counts(runs, out: Path) -> tuple[dict, list[dict]]:
    from jamanalysis.runs.rundir import RunDir

    status = {}
    for r in runs:
        rd = RunDir(out / "runs" / r.name)
        st = rd.status()
        status[r.name] = (st if st in ("complete", "failed", "running")
                          else "interrupted" if st == "partial" or rd.log_path.is_file() else "pending")
    c = {"runs": len(runs), **{k: sum(v == k for v in status.values())
                               for k in ("complete", "failed", "running", "interrupted", "pending")}}
    return c, status


def _scale_note(data) -> str:
    """What the runs are, from their parameters (N, seeds, pressures)."""
    pk = [p for p in data.packings if p.kind == "run"]
    if not pk:
        return "No complete runs yet."
    ns = sorted({p.params.get("n") for p in pk if p.params.get("n") is not None})
    seeds = sorted({p.params.get("seed") for p in pk if p.params.get("seed") is not None})
    ps = sorted({p.params.get("pressure") for p in pk if p.params.get("pressure") is not None})
    backends = sorted({str(p.params.get("backend")) for p in pk})
    return (f"Runs: N = {', '.join(map(str, ns))}; {len(seeds)} seed(s) at most per point; P_a = {ps[0]:.3g} … "
            f"{ps[-1]:.3g}; backend {', '.join(backends)}. The paper: N = 10^4, 6 seeds, P_a down to 1e-6.")


def write_paper(out: str | os.PathLike, *, runs, rattlers: str | None = None, figures=None,
                progress=lambda m: None) -> dict:
    """Write the paper page, figures and claims of the sweep directory ``out`` (see the module
    notes) from its ``runs`` (:func:`load_preset`). ``rattlers``: the rattler rule of the
    analysis (default: each run's own, the preset's ``rattlers``)."""
    from jamanalysis.report import PACKING_COLUMNS, packing_row
    from jamanalysis.report.inputs import collect

    from .claims import evaluate
    from .figures import draw_paper_figures
    from .page import render_paper_html
    from .select import PaperData

    out = Path(out)
    counts, status = _counts(runs, out) if runs else ({"runs": 0, "complete": 0, "failed": 0, "pending": 0}, {})
    done = [str(out / "runs" / name) for name, st in status.items() if st == "complete"]
    progress(f"[paper] reading {len(done)} complete run(s)")
    packings = collect(done, rattlers=rattlers, progress=progress) if done else []
    data = PaperData.load(packings, runs)
    rules = sorted({str((pk.record or {}).get("rattler_rule")) for pk in packings if pk.record})
    rule_text = ", ".join(rules) if rules else (rattlers or "-")
    counts["jammed"] = sum(1 for pk in packings if pk.jammed)
    note = _scale_note(data)
    tmp = Path(tempfile.mkdtemp(prefix=".figures.", suffix=".tmp", dir=out))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        figdir = tmp / "figures"
        figdir.mkdir()
        figs, skipped = draw_paper_figures(data, figdir, quantity="phi", only=figures, progress=progress)
        old = out / "figures"
        if old.exists():
            shutil.rmtree(old)
        os.replace(figdir, old)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    claims = evaluate(data, "phi")
    # the same rules on phi_all (every particle): the paper's quoted phi values sit there
    # (docs/validation.md), so both verdicts are shown
    from .page import claim_reason

    for c, c_all in zip(claims, evaluate(data, "phi_all")):
        c["verdict_phi_all"] = c_all["verdict"]
        c["reason_phi_all"] = claim_reason(c_all)
    blocks: dict[str, dict] = {}
    for r in runs:
        for b in r.blocks:
            row = blocks.setdefault(b, {"block": b, "runs": 0, "complete": 0, "jammed": 0})
            row["runs"] += 1
            row["complete"] += status.get(r.name) == "complete"
    jammed = {data.run_name(pk) for pk in packings if pk.jammed}
    for r in runs:
        for b in r.blocks:
            blocks[b]["jammed"] += r.name in jammed
    warnings = []
    casc = [pk.label for pk in packings if (pk.record or {}).get("rattler_cascade")]
    if casc:
        warnings.append(f"{len(casc)} packing(s) cascade under the rattler rule {rule_text!r} (phi, Z undefined: left "
                        f"out of the phi and Z points): {', '.join(casc[:5])}" + (" ..." if len(casc) > 5 else ""))
    unj = [pk.label for pk in packings if pk.jammed is False]
    if unj:
        warnings.append(f"{len(unj)} run(s) stopped at the time cap without meeting the jammed criterion; their final "
                        "packings are kept and counted in each figure's caption")
    payload = {
        "generator": GENERATOR, "version": __version__,
        "title": "The paper's figures and claims, reproduced from runs",
        "scale_note": note, "rattlers": rule_text, "counts": counts, "warnings": warnings,
        "claims": claims,
        "figures": [{"name": f.name, "caption": f.caption, "files": f.files, "data": f.data} for f in figs],
        "skipped_figures": skipped,
        "blocks": list(blocks.values()),
        "packings": [packing_row(pk) for pk in packings],
        "packing_columns": [c for c in PACKING_COLUMNS if c not in ("source", "warnings", "kind")],
    }
    payload = clean_json(_plain(payload))
    atomic_write_text(out / "claims.json", dumps_json(payload["claims"]))
    atomic_write_text(out / "paper.json", dumps_json(payload))
    atomic_write_text(out / "report.html", render_paper_html(payload))
    tally = {v: sum(1 for c in claims if c["verdict"] == v) for v in ("holds", "fails", "inconclusive")}
    progress(f"[paper] wrote {out}/report.html: {len(figs)} figures; claims: {tally['holds']} hold, "
             f"{tally['fails']} fail, {tally['inconclusive']} inconclusive")
    return payload


def _plain(obj):
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj
