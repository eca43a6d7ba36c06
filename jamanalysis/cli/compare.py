"""``jamanalyze compare DIR... [-o OUT]``: the backends of the same protocol compared over
seeds (:mod:`jamanalysis.runs.compare`)."""

from __future__ import annotations

import sys

from jamanalysis.cli._args import number

PROG = "jamanalyze"


def cmd_compare(args) -> int:
    from jamanalysis.runs.compare import compare, format_table

    res = compare(args.dirs, args.out, alpha=args.alpha, jammed_only=args.jammed_only)
    for w in res.warnings:
        print(f"{PROG}: warning: {w}", file=sys.stderr)
    sys.stdout.write(format_table(res))
    if args.out:
        print(f"{PROG}: wrote {args.out}/compare.json, compare.csv, compare.png", file=sys.stderr)
    return 0


def _alpha(text: str) -> float:
    import argparse

    v = number("--alpha", positive=True)(text)
    if not v < 1:
        raise argparse.ArgumentTypeError(f"--alpha must be below 1, not {text!r}")
    return v


def register(sub) -> None:
    """Add the ``compare`` command to the ``jamanalyze`` subparsers."""
    c = sub.add_parser(
        "compare", help="compare the packings of different backends (same parameters, over seeds)",
        description="For runs that share every parameter but the backend and the seed (and --ranks, --timeout), "
        "compare each backend's ensemble of phi_all, Z_all, phi, Z (under the runs' rattler rule), "
        "rattler_fraction, f_slide and t_jam: Welch's t-test per quantity, Holm's correction over the quantities "
        "of each pair of backends (a verdict needs >= 2 runs per backend). Inputs: run directories, or sweep "
        "directories searched for them. Prints a table; with -o writes OUT/compare.json, OUT/compare.csv and "
        "OUT/compare.png.")
    c.add_argument("dirs", nargs="+", metavar="DIR", help="run or sweep directory")
    c.add_argument("-o", "--out", metavar="OUT", help="output directory (made if absent)")
    c.add_argument("--alpha", type=_alpha, default=0.05, metavar="A",
                   help="family-wise false 'differ' rate per pair of backends (default 0.05)")
    c.add_argument("--jammed-only", action="store_true",
                   help="leave out runs whose final stage did not meet the jammed criterion")
    c.set_defaults(func=cmd_compare)
