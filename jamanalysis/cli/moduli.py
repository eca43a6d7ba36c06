"""``jamanalyze moduli``: elastic moduli of a packing by strain probes on the run's engine
(LAMMPS or the reference engine) and by the stiffness matrix (:mod:`jamanalysis.runs.probes`,
:mod:`jamanalysis.moduli`).

* ``jamanalyze moduli RUN_DIR [--json OUT] [--strain EPS] [--route both|probe|hessian]
  [--sliding slip|free|stick] [--probe-path step|quasistatic]``: a run directory's final state;
* ``jamanalyze moduli ATOMS --contacts LOCAL --mu MU [--kn KN --kt KT]``: the stiffness
  route on dumps (no engine).
"""

from __future__ import annotations

import sys
from pathlib import Path

from jamanalysis.cli._args import integer, number

PROG = "jamanalyze"


def _table(res: dict) -> str:
    rows = [("", "strain probe", "hessian", "difference")]

    def line(name, block):
        p, h = block.get("strain_probe"), block.get("hessian")
        d = (p - h) / abs(h) if p is not None and h else None
        rows.append((name, "-" if p is None else f"{p:.6g}", "-" if h is None else f"{h:.6g}",
                     "-" if d is None else f"{100 * d:+.3g} %"))

    line("K", res["bulk_modulus"])
    line("G", res["shear_modulus"])
    line("K affine", res["affine"]["bulk_modulus"])
    line("G affine", res["affine"]["shear_modulus"])
    width = [max(len(r[k]) for r in rows) for k in range(4)]
    out = ["  ".join(c.rjust(w) if k else c.ljust(w) for k, (c, w) in enumerate(zip(r, width))) for r in rows]
    if res.get("probe_backend"):
        path = res.get("probe_path")
        out.append(f"strain probes on {res['probe_backend']}" + (f" ({path} path)" if path and path != "step" else ""))
    z, p = res.get("Z"), res.get("pressure")
    out.append(f"Z = {z:.4f}" if isinstance(z, float) else "Z = -")
    out.append(f"pressure = {p:.6g}" if isinstance(p, float) else "pressure = -")
    lin = res.get("linearity")
    if lin:
        out.append(f"linearity (eps = {lin['strain']:g} vs eps/2): K {100 * lin['bulk_modulus']:+.2g} %, "
                   f"G {100 * lin['shear_modulus']:+.2g} %")
    q = res.get("quench")
    if q:
        noise = max(q["stress_noise"]["base"], q["stress_noise"]["probes"])
        out.append(f"quench noise {noise:.2e} (K eps / 100 = {q['target_noise']:.2e})")
    sl = res.get("sliding_contacts") or {}
    if "reached_cap" in sl:
        out.append(f"contacts at the Coulomb cap: base {sl['base_at_cap']}, reaching it in a probe (at most) "
                   f"{sl['reached_cap']}, leaving it {sl['left_cap']}; contacts made {sl['made']}, lost {sl['lost']}")
    for n in res.get("notes", []):
        out.append(f"note: {n}")
    return "\n".join(out) + "\n"


def cmd_moduli(args) -> int:
    from jamanalysis._util import atomic_write_text, check_output_path, dumps_json
    from jamanalysis.errors import InputError

    src = Path(args.input)
    if args.json and args.json != "-":
        check_output_path(args.json, [args.input, args.contacts])
    if not src.exists():
        raise InputError(src, "no such file or directory")
    if src.is_dir():
        for opt, val in (("--contacts", args.contacts), ("--mu", args.mu), ("--kn", args.kn), ("--kt", args.kt)):
            if val is not None:
                raise InputError(opt, "is for dumps; a run directory has its own contacts and parameters")
        from jamanalysis.runs.probes import probe_moduli

        def say(message: str) -> None:
            print(f"{PROG} moduli: {message}", file=sys.stderr, flush=True)

        res = probe_moduli(src, route=args.route, strain=args.strain, sliding=args.sliding,
                           slide_tol=args.slide_tol, progress=say, jobs=args.jobs, workdir=args.workdir,
                           path=args.probe_path)
    else:
        if args.contacts is None:
            raise InputError("--contacts", "the stiffness route of a dump needs its contact dump (with forces)")
        if args.mu is None:
            raise InputError("--mu", "the stiffness route of a dump needs the friction coefficient")
        if args.route not in ("both", "hessian"):
            raise InputError("--route", "dumps have only the stiffness route (strain probes need a run directory)")
        for opt, val in (("--strain", args.strain_given), ("--workdir", args.workdir),
                         ("--probe-path", args.probe_path != "step")):
            if val:
                raise InputError(opt, "is for the strain probes of a run directory")
        from jamanalysis.runs.probes import dumps_moduli

        res = dumps_moduli(src, args.contacts, mu=args.mu, kn=1.0 if args.kn is None else args.kn,
                           kt=1.0 if args.kt is None else args.kt, sliding=args.sliding, slide_tol=args.slide_tol)
    if args.json == "-":
        sys.stdout.write(dumps_json(res))
        return 0
    if args.json:
        atomic_write_text(args.json, dumps_json(res))
        print(f"{PROG}: wrote {args.json}", file=sys.stderr)
    sys.stdout.write(_table(res))
    return 0


class _Strain:
    """``--strain``: a positive number at most 1e-2; remembers that it was given."""

    def __call__(self, text: str) -> float:
        import argparse

        v = number("--strain", positive=True)(text)
        if v > 1e-2:
            raise argparse.ArgumentTypeError(f"--strain must be at most 1e-2, not {text!r}")
        return v


def register(sub) -> None:
    """Add the ``moduli`` command to the ``jamanalyze`` subparsers."""
    import argparse

    from jamanalysis.moduli import SLIDING_MODELS
    from jamanalysis.runs.probes import DEFAULT_STRAIN, PATHS, ROUTES

    class _Given(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            setattr(namespace, self.dest, values)
            namespace.strain_given = True

    m = sub.add_parser(
        "moduli", help="bulk and shear moduli: strain probes (LAMMPS, reference engine) and the stiffness matrix",
        description="Elastic moduli of a packing. RUN_DIR (a complete run directory of the LAMMPS or the reference "
        "backend): the final state is quenched at fixed cell, strained by +-EPS (and +-EPS/2) in each of the 6 "
        "Voigt components and quenched again, on the run's engine (LAMMPS: one process per probe; the reference "
        "engine: the probes shared among the processes); the stiffness tensor is the central difference of the "
        "stresses. Beside it the stiffness-matrix (Hessian) route on the same quenched packing (runs of other "
        "backends: --route hessian). ATOMS --contacts LOCAL --mu MU: the stiffness route alone on dumps. Prints a "
        "table; --json writes everything.")
    m.add_argument("input", metavar="RUN_DIR|ATOMS", help="run directory, or atom dump (text or .gz)")
    m.add_argument("--json", metavar="OUT", help="write the results as JSON ('-': standard output, no table)")
    m.add_argument("--strain", type=_Strain(), default=DEFAULT_STRAIN, action=_Given, metavar="EPS",
                   help=f"strain amplitude of the probes (default {DEFAULT_STRAIN:g})")
    m.add_argument("--route", choices=ROUTES, default="both",
                   help="both (default), probe (strain probes only) or hessian (stiffness matrix only, on final/)")
    m.add_argument("--probe-path", choices=PATHS, default="step",
                   help="how each probe strain is applied: step (default; one affine jump, then the quench) or "
                   "quasistatic (LAMMPS only: the cell deformed slowly by fix deform, the rate lowered towards the "
                   "end, then the quench; the linear response where contacts sit at the Coulomb cap)")
    m.add_argument("--sliding", choices=SLIDING_MODELS, default="slip",
                   help="stiffness route: the contacts at the Coulomb cap (default slip)")
    m.add_argument("--slide-tol", type=number("--slide-tol"), default=0.01, metavar="TOL",
                   help="a contact is at the Coulomb cap when |F_t| >= (1 - TOL) mu F_n (default 0.01)")
    m.add_argument("--jobs", type=integer("--jobs", 1), default=None, metavar="N",
                   help="engine processes at once (default: up to 2)")
    m.add_argument("--workdir", metavar="DIR",
                   help="keep the probes' engine inputs, logs and dumps in DIR (default: a temporary directory)")
    m.add_argument("--contacts", metavar="LOCAL", help="dumps: the local contact dump with forces "
                   "(patom1 patom2 dist force p1 p2 p3 p4)")
    m.add_argument("--mu", type=number("--mu"), help="dumps: the friction coefficient")
    m.add_argument("--kn", type=number("--kn", positive=True), help="dumps: normal spring constant (default 1)")
    m.add_argument("--kt", type=number("--kt"), help="dumps: tangential spring constant (default 1)")
    m.set_defaults(func=cmd_moduli, strain_given=False)
