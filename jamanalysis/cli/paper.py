"""``jamanalyze paper``: the paper's Figs. 2–8 as one resumable sweep, then its figures and
claims (:mod:`jamanalysis.paper`)."""

from __future__ import annotations

import argparse
import os
import sys

from jamanalysis.cli._args import integer
from jamanalysis.runs.params import RATTLER_RULE_NAMES

FIGURE_NAMES = ("2", "3A", "3B", "3C", "4", "5", "6", "7", "8")


def _figures(text: str) -> list[str]:
    out = []
    for f in (t.strip() for t in text.split(",")):
        f = f[:-1] + f[-1].upper() if f else f
        if f not in FIGURE_NAMES:
            raise argparse.ArgumentTypeError(f"--figures: unknown figure {f!r} (choose from {','.join(FIGURE_NAMES)})")
        out.append(f)
    return out


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def register(subparsers) -> None:
    s = subparsers.add_parser(
        "paper", help="reproduce the paper's figures and check its claims (a resumable sweep)",
        description="Run the sweep of a preset (the paper's Figs. 2-8 at a scale: tiny, small, paper; or your own "
                    "copy of one, --preset FILE), then write DIR/report.html (claims table and figures), "
                    "DIR/claims.json, DIR/paper.json and DIR/figures/ beside the sweep's results.csv and "
                    "ensemble.csv. Rerun the same command to continue an interrupted sweep.")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--scale", choices=("tiny", "small", "paper"), default="tiny",
                   help="tiny: N = 200, 2 seeds, P >= 1e-3 (about 15 min on 2 cores); small: N = 1000, 3 seeds, "
                        "P down to 1e-4 (hours); paper: N = 10^4, 6 seeds, the paper's pressures (a cluster). "
                        "Default tiny")
    g.add_argument("--preset", metavar="FILE", help="a sweep file of [[block]] tables named figX / figX-... "
                   "(copy a shipped preset: jamanalyze paper --scale S --print-preset > FILE)")
    s.add_argument("--out", metavar="DIR", help="sweep directory (required unless --dry-run or --print-preset)")
    s.add_argument("--workers", type=integer("--workers", 1), default=None, metavar="K",
                   help="runs at a time (default: the cores of this machine)")
    s.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local: processes on this machine (default); dask: Dask distributed")
    s.add_argument("--scheduler", metavar="ADDR", help="address of a running Dask scheduler (implies --executor dask)")
    s.add_argument("--figures", type=_figures, metavar="2,3A,...",
                   help="draw only these figures (default all: " + ",".join(FIGURE_NAMES) + "); all runs are run")
    s.add_argument("--rattlers", choices=RATTLER_RULE_NAMES,
                   help="rattler rule of the figures and claims (default: the runs' own, the preset's backbone)")
    s.add_argument("--dry-run", action="store_true",
                   help="print the runs, their count and the estimated core-hours; run nothing, write nothing")
    s.add_argument("--report-only", action="store_true",
                   help="write the page, figures and claims from the runs already complete; run nothing")
    s.add_argument("--print-preset", action="store_true", help="print the preset file (to copy and edit) and exit")
    s.set_defaults(func=cmd_paper)


def cmd_paper(args) -> int:
    from jamanalysis.errors import InputError
    from jamanalysis.paper import load_preset, preset_path, run_paper, write_paper
    from jamanalysis.paper.estimate import estimate, format_estimate
    from jamanalysis.runs.sweep import check_failed, format_plan

    if args.print_preset:
        path = args.preset or preset_path(args.scale)
        try:
            with open(path, encoding="utf-8") as f:
                sys.stdout.write(f.read())
        except OSError as e:
            raise InputError(path, f"cannot read: {e.strerror}")
        return 0
    if args.out is None and not args.dry_run:
        raise InputError(None, "the following arguments are required: --out")
    runs, path = load_preset(args.scale, args.preset)
    workers = args.workers or _cores()
    if args.dry_run:
        sys.stdout.write(format_plan(runs))
        sys.stdout.write(format_estimate(estimate(runs), workers))
        return 0

    def progress(m):
        print(f"jamanalyze: {m}", file=sys.stderr, flush=True)

    if args.report_only:
        if not os.path.isdir(os.path.join(args.out, "runs")):
            raise InputError(args.out, "has no runs/ (run `jamanalyze paper` without --report-only first)")
        write_paper(args.out, runs=runs, rattlers=args.rattlers, figures=args.figures, progress=progress)
        return 0
    executor = "dask" if args.scheduler else args.executor
    result = run_paper(runs, args.out, source=str(path), workers=workers, executor=executor,
                       scheduler=args.scheduler, rattlers=args.rattlers, figures=args.figures, progress=progress)
    check_failed(result)
    return 0
