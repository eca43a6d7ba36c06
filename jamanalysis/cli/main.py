"""The ``jamanalyze`` command line."""

from __future__ import annotations

import argparse
import io
import re
import sys
import time
from pathlib import Path

import numpy as np

from jamanalysis import __version__
from jamanalysis.cli._args import integer, number
from jamanalysis._util import atomic_write_text, check_output_path, dumps_json, tune_allocator
from jamanalysis.errors import BackendError, InputError, ParameterError, WriteError, refused_write
from jamanalysis.runs.params import RATTLER_RULE_NAMES

PROG = "jamanalyze"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message):
        raise InputError(None, message)


def _contact_columns(text: str | None) -> dict | str | None:
    if not text:
        return None
    if "=" not in text and text.strip().lower() == "liggghts":
        return "liggghts"
    out = {}
    for part in text.split(","):
        role, sep, name = part.partition("=")
        if not sep or not role.strip() or not name.strip():
            raise InputError("--contact-columns", f"expected ROLE=COLUMN[,ROLE=COLUMN...] or liggghts, got {part!r}")
        out[role.strip()] = name.strip()
    return out


TABLE_FIELDS = (
    ("timestep", "{}"), ("n_particles", "{}"), ("n_contacts", "{}"), ("n_rattlers", "{}"),
    ("rattler_fraction", "{:.4f}"), ("rattler_cascade", "{}"), ("rattler_rule", "{}"), ("phi", "{:.6f}"),
    ("phi_all", "{:.6f}"),
    ("Z", "{:.4f}"), ("Z_all", "{:.4f}"), ("f_slide", "{:.4f}"), ("pressure", "{:.6e}"),
)


def format_table(records: list[dict]) -> str:
    """A readable table of analysis records (one column per frame)."""
    out = io.StringIO()
    width = max(len(k) for k, _ in TABLE_FIELDS) + 2
    for k, fmt in TABLE_FIELDS:
        cells = []
        for r in records:
            v = r.get(k)
            cells.append("-" if v is None else fmt.format(v))
        out.write(f"{k:<{width}}" + "  ".join(f"{c:>14}" for c in cells) + "\n")
    for key in ("pressure_tensor", "kinetic_pressure_tensor"):
        for comp in ("xx", "yy", "zz", "xy", "xz", "yz"):
            cells = []
            for r in records:
                t = r.get(key)
                cells.append("-" if t is None else f"{t[comp]:.6e}")
            if all(c == "-" for c in cells):
                continue
            label = ("P" if key == "pressure_tensor" else "P_kin") + "_" + comp
            out.write(f"{label:<{width}}" + "  ".join(f"{c:>14}" for c in cells) + "\n")
    return out.getvalue()


def _small_pages() -> None:
    """Have numpy stop asking for transparent huge pages for its arrays.

    On this VM (THP ``madvise`` mode, defrag on madvise) each huge page numpy asks for is
    compacted and zeroed on first touch: ``analyze`` of the 409,600-particle wide benchmark
    frame spent 1.6-2.5 s of system time doing so, 0.22-0.24 s without (wall 4.5-6.7 s
    against 3.0-3.3 s, same run, loaded 2-core machine). Worker processes fork from here
    and inherit it.
    """
    try:
        from numpy._core.multiarray import _set_madvise_hugepage
    except ImportError:  # numpy < 2
        try:
            from numpy.core.multiarray import _set_madvise_hugepage
        except ImportError:
            return
    _set_madvise_hugepage(False)


def cmd_analyze(args) -> int:
    _small_pages()
    # Overflow in absurd (but finite) input must not surface as numpy warnings.
    with np.errstate(all="ignore"):
        return _analyze_command(args)


class _FrameJob:
    """The analysis of one frame by ``jamanalyze analyze`` (picklable: frames of a
    trajectory are analysed in worker processes)."""

    def __init__(self, args):
        self.mu, self.min_contacts, self.slide_tol = args.mu, args.min_contacts, args.slide_tol
        self.rattlers = args.rattlers
        self.per_particle, self.structure = bool(args.per_particle), bool(args.structure)
        self.forces = bool(args.forces or args.forces_plot)

    def __call__(self, frame, contacts):
        """(record, cascade note, (frame, per-particle table) or None, structure or None,
        force statistics or None (:data:`_NO_FORCES` for contacts without forces))."""
        from jamanalysis.analysis import Packing

        # a cascade is reported by the command, through the record, not as a Python warning
        p = Packing(mu=self.mu, min_contacts=self.min_contacts, slide_tol=self.slide_tol,
                    rattlers=self.rattlers, warn=False).compute(frame, contacts)
        table = st = None
        if self.per_particle and frame.n:
            from jamanalysis.peratom import per_particle_table

            table = (frame, per_particle_table(frame, contacts, p.z, p.rattler, self.mu))
        if self.structure and frame.n:
            from jamanalysis.structure import structure

            st = structure(frame)
        fs = None
        if self.forces:
            if contacts.n and not contacts.has_forces:
                fs = _NO_FORCES
            else:
                from jamanalysis.forcestats import force_statistics

                fs = {"timestep": int(frame.timestep), "rattler_rule": p.record["rattler_rule"],
                      **force_statistics(contacts, frame.n, p.rattler, volume=frame.box.volume)}
        return p.record, p.cascade_note, table, st, fs


#: What :class:`_FrameJob` gives for force statistics of contacts that carry no forces.
_NO_FORCES = "no contact forces"


class _Progress:
    """Progress of a long trajectory on stderr: nothing in the first 2 s, then a line
    rewritten in place on a terminal, else a line every 10 s."""

    def __init__(self, stream):
        self.stream = stream
        self.tty = stream.isatty()
        self.start = time.monotonic()
        self.last = 0.0
        self.shown = False

    def __call__(self, done: int, timestep: int, fraction: float | None) -> None:
        now = time.monotonic()
        if now - self.start < 2.0 or now - self.last < (0.25 if self.tty else 10.0):
            return
        self.last = now
        where = f", {100 * fraction:.0f}% of the file" if fraction is not None else ""
        text = f"{PROG}: {done} frame(s) analysed (timestep {timestep}{where}, {now - self.start:.0f} s)"
        if self.tty:
            print("\r" + text, end="", file=self.stream, flush=True)
            self.shown = True
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.shown:
            print(file=self.stream)


_NUMBER_TEXT = re.compile(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _print_notes(records: list[dict], cascades: list) -> None:
    """The records' notes on stderr: a cascade as a warning per frame; any other note once,
    notes that differ only in their numbers (one per frame of a trajectory) once with a
    count of the frames that had one like it."""
    first: dict[str, str] = {}
    count: dict[str, int] = {}
    for rec, cascade in zip(records, cascades):
        for note in rec["notes"]:
            if rec["rattler_cascade"] and note == cascade:
                print(f"{PROG}: warning: timestep {rec['timestep']}: {note}", file=sys.stderr)
                continue
            key = _NUMBER_TEXT.sub("#", note)
            if key not in first:
                first[key] = note
                count[key] = 0
                print(f"{PROG}: note: {note}", file=sys.stderr)
            elif note != first[key]:
                count[key] += 1
    for key, more in count.items():
        if more:
            print(f"{PROG}: note: {more} more frame(s) had the note '{first[key]}' with other numbers",
                  file=sys.stderr)


def _analyze_command(args) -> int:
    import jamanalysis.analysis  # noqa: F401  (before worker processes fork: imported once)
    from jamanalysis.peratom import per_particle_csv, per_particle_dump_frame
    from jamanalysis.pipeline import default_jobs, map_frames, parse_frame_selector
    from jamanalysis.structure import require_freud

    select = parse_frame_selector(args.frame)
    jobs = default_jobs() if args.jobs is None else args.jobs
    if jobs < 1:
        raise InputError("--jobs", "must be at least 1")
    if args.mu is not None and args.mu < 0:
        raise InputError("--mu", "must be non-negative")
    if not 0 <= args.slide_tol < 1:
        raise InputError("--slide-tol", "must be in [0, 1)")
    protect = [args.atoms, args.contacts]
    for out in (args.json, args.per_particle, args.structure, args.forces, args.forces_plot):
        if out and out != "-":
            check_output_path(out, protect)
    for opt, out in (("--forces", args.forces), ("--forces-plot", args.forces_plot)):
        if not out:
            continue
        if out == "-":
            raise InputError(opt, "needs a file name (standard output is for --json -)")
        if not args.contacts:
            raise InputError(opt, "needs contact forces: give the contact dump with --contacts LOCAL "
                             "(contacts from positions carry no forces)")
    if args.forces_plot:
        if Path(args.forces_plot).suffix.lower() not in (".png", ".svg", ".pdf"):
            raise InputError("--forces-plot", f"the file name must end in .png, .svg or .pdf, got {args.forces_plot!r}")
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise InputError("--forces-plot", "needs matplotlib (pip install 'jamanalysis[plot]')") from None
    if args.structure:
        if args.structure == "-":
            raise InputError("--structure", "needs a file name (standard output is for --json -)")
        try:
            require_freud()
        except ImportError as e:
            raise InputError("--structure", str(e)) from None
    structures = []
    forces = []
    records = []
    cascades = []  # per record: its rattler-cascade note, or None
    per_particle = []
    # the per-atom columns the analysis reads (masses and velocities: the kinetic tensor;
    # types: the per-particle dump); the others are not converted
    fields = ("mass", "v", "type") if args.per_particle else ("mass", "v")
    progress = _Progress(sys.stderr)
    try:
        for record, cascade, table, st, fs in map_frames(
                _FrameJob(args), args.atoms, args.contacts, frame=select, jobs=jobs,
                contact_columns=_contact_columns(args.contact_columns), radius=args.radius,
                warn=lambda m: print(f"{PROG}: warning: {m}", file=sys.stderr), allow_empty=True, fields=fields,
                progress=progress if select == "all" else None):
            records.append(record)
            cascades.append(cascade)
            if table is not None:
                per_particle.append(table)
            if st is not None:
                structures.append(st)
            if fs is not None:
                forces.append(fs)
    finally:
        progress.close()
    if any(isinstance(fs, str) for fs in forces):  # _NO_FORCES (a copy of it from a worker process)
        raise InputError("--forces" if args.forces else "--forces-plot",
                         f"needs contact forces, which the contact dump {args.contacts} does not list "
                         "(map its force columns with --contact-columns)")
    if args.per_particle:
        if Path(args.per_particle).suffix.lower() == ".dump":  # a LAMMPS dump (OVITO reads it)
            from jamanalysis.io.write import write_custom_dump

            write_custom_dump(args.per_particle, [per_particle_dump_frame(f, t) for f, t in per_particle], protect)
        else:
            atomic_write_text(args.per_particle, per_particle_csv(per_particle, select == "all"), protect)
    if args.structure:
        atomic_write_text(args.structure, dumps_json(structures if select == "all" else
                                                     (structures[0] if structures else None)), protect)
    if args.forces:
        atomic_write_text(args.forces, dumps_json(forces if select == "all" else (forces[0] if forces else None)),
                          protect)
    if args.forces_plot and forces:
        from jamanalysis.plots import force_statistics_figure, save_figure

        # the last analysed frame (with --frame all, the trajectory's last)
        save_figure(force_statistics_figure(forces[-1], title=f"timestep {forces[-1]['timestep']}"),
                    args.forces_plot, protect)
    # notes and warnings once the work has succeeded (an error is then the only line)
    _print_notes(records, cascades)
    payload = records if select == "all" else records[0]
    if args.json == "-":
        sys.stdout.write(dumps_json(payload))
    elif args.json:
        atomic_write_text(args.json, dumps_json(payload), protect)
    if args.json != "-":
        sys.stdout.write(format_table(records))
    return 0


def cmd_demo(args) -> int:
    from jamanalysis.cli.demo import run_demo
    return run_demo(Path(args.out), Path(args.runs) if args.runs else None)


def _register_optional(sub) -> None:
    """Commands that live in their own modules: each module has ``register(subparsers)``."""
    import importlib

    for name in ("jamanalysis.cli.run", "jamanalysis.cli.sweep", "jamanalysis.cli.fit", "jamanalysis.cli.report",
                 "jamanalysis.cli.paper", "jamanalysis.cli.compare", "jamanalysis.cli.moduli"):
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        mod.register(sub)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command-line parser; with ``command`` one of this module's own commands
    (``analyze``, ``demo``), the parser of that command only: the other commands' modules
    are not imported (0.13 s of a one-frame analysis), and such a parser reads the same
    arguments as the whole one."""
    p = _Parser(prog=PROG, description="Analysis of frictional granular packings from LAMMPS-format dumps.")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    a = sub.add_parser("analyze", help="phi, Z, rattlers, mobilization and stress of dumped packings",
                       description="Analyse frames of a LAMMPS atom dump (and optionally a local contact dump).")
    a.add_argument("atoms", metavar="ATOMS", help="atom dump (text or .gz)")
    a.add_argument("--contacts", metavar="LOCAL", help="local contact dump (default layout: patom1 patom2 "
                   "dist force p1 p2 p3 p4); without it contacts come from positions")
    a.add_argument("--contact-columns", metavar="ROLE=COL,...",
                   help="map roles id1,id2,dist,fn,ftx,fty,ftz (or fnx,fny,fnz for a normal-force vector, "
                   "overlap) to the contact dump's column names; 'liggghts' for a LIGGGHTS dump of "
                   "compute pair/gran/local id force_normal force_tangential delta")
    a.add_argument("--mu", type=float, help="sliding friction coefficient (for mobilization, f_slide and the default z_min)")
    a.add_argument("--frame", default="last", help="last (default), all, or a frame index (negative from the end)")
    a.add_argument("--min-contacts", type=integer("--min-contacts"), metavar="K", help="z_min of the rattler rule (default 4 if mu > 0.01 else 6)")
    a.add_argument("--rattlers", choices=RATTLER_RULE_NAMES, default="kcore",
                   help="rattler rule: kcore (default: z_i < z_min, iterated until nothing changes), one-round "
                   "(z_i < z_min once), two-round (once more among the rest), backbone (particles with fewer "
                   "than 2 load-bearing contacts, iterated; needs --contacts, else kcore)")
    a.add_argument("--slide-tol", type=number("--slide-tol"), default=0.01, metavar="T",
                   help="f_slide counts contacts with F_s/(mu F_n) >= 1 - T (default 0.01)")
    a.add_argument("--radius", type=number("--radius"), help="radius for dumps without a radius/diameter column")
    a.add_argument("--json", metavar="OUT", help="write JSON to OUT ('-' for stdout)")
    a.add_argument("--per-particle", metavar="OUT.csv|OUT.dump",
                   help="write id,z,rattler,xi_max and the stress/atom columns sxx..syz per particle: CSV, or a "
                   "LAMMPS dump (with x y z radius) for a name ending in .dump")
    a.add_argument("--structure", metavar="OUT.json", help="write g(r) and S(q) of the particle centres (needs freud)")
    a.add_argument("--forces", metavar="OUT.json",
                   help="write force statistics (needs --contacts with forces): P(F_n/<F_n>) and P(F_t/<F_t>) "
                   "on linear and logarithmic bins with their exponential tails, the strong and weak networks "
                   "(stress shares, fabric), P(z) and the contact orientations")
    a.add_argument("--forces-plot", metavar="OUT.png",
                   help="draw those force statistics (.png, .svg or .pdf; the last frame with --frame all)")
    a.add_argument("--jobs", type=integer("--jobs", 1), metavar="K",
                   help="with --frame all, analyse frames in K worker processes (default: the cores); "
                   "the output does not depend on K")
    a.set_defaults(func=cmd_analyze)

    # further commands register themselves here (one line each)
    if command not in OWN_COMMANDS:
        _register_optional(sub)

    d = sub.add_parser("demo", help="run a small protocol study on LAMMPS and write its report")
    d.add_argument("--out", default="demo-report", help="report directory (default demo-report)")
    d.add_argument("--runs", help="directory of the runs (default demo-runs beside the report)")
    d.set_defaults(func=cmd_demo)
    return p


#: The commands :func:`build_parser` defines itself.
OWN_COMMANDS = ("analyze", "demo")

#: Parameters whose option is not ``--`` + the name with ``_`` → ``-``.
FLAGS = {"pressure_target": "--pressure"}


def flag(param: str) -> str:
    """The command-line option of a library parameter (``max_time`` → ``--max-time``)."""
    return FLAGS.get(param, "--" + param.replace("_", "-"))


def flag_message(e: ParameterError) -> str:
    """``e`` worded for the command line: the parameter named by its option."""
    text = f"{flag(e.param)}: {e.message}"
    return text + (f" ({e.where})" if e.where else "")


def main(argv=None) -> int:
    tune_allocator()
    try:
        words = list(sys.argv[1:] if argv is None else argv)
        args = build_parser(words[0] if words and words[0] in OWN_COMMANDS else None).parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # recorded by commands that log their call
        return args.func(args)
    except ParameterError as e:
        print(f"{PROG}: error: {flag_message(e)}", file=sys.stderr)
        return 2
    except InputError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except BackendError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 3
    except WriteError as e:  # the system refused a write: disk full, file-size limit, quota, read-only
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 4
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except OSError as e:
        if not refused_write(e, access=False):  # (a permission error may be a read: not told apart here)
            raise
        print(f"{PROG}: error: {WriteError.from_oserror(e)}", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
