"""Run one run from a JSON spec: ``python -m jamanalysis.runs.worker SPEC.json``.

The spec is ``{"params": {...}, "out": DIR, "resume": bool}``: ``params`` are
:class:`~jamanalysis.runs.params.RunParams` fields (checked by
:meth:`~jamanalysis.runs.params.RunParams.from_mapping`), ``out`` the run directory (a
relative one is taken from the current directory), ``resume`` whether to continue the run
``out`` holds. A sweep writes one into each run directory (``DIR/spec.json``) and starts
this module as a process per run.

The run's progress lines go to stderr as ``jamanalyze run`` prints them, and an error as
one ``jamanalyze: error: ...`` line; the exit status is the command line's (0, 2 bad input,
3 backend failure, 4 a write the system refused, 130 interrupted: SIGTERM too, which a
sweep's worker also gets when its sweep dies). The structured record is the run's
``events.jsonl``: when the run fails before the runner writes it an error event (bad
parameters, an unreadable spec), the worker appends one itself, where the run directory
exists.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from jamanalysis._util import tune_allocator
from jamanalysis.errors import InputError
from jamanalysis.runs.events import append_event, error_event, exit_code

__all__ = ["load_spec", "run_spec", "main"]

PROG = "jamanalyze"


def load_spec(spec: "dict | str | os.PathLike") -> dict:
    """A spec as a dict (``spec`` a dict, or the path of its JSON file), its keys checked.

    Raises
    ------
    InputError
        An unreadable file, or a spec without ``params`` and ``out``.
    """
    source = None
    if not isinstance(spec, dict):
        source = Path(spec)
        try:
            spec = json.loads(source.read_text())
        except (OSError, ValueError) as e:
            raise InputError(source, f"cannot read the run spec: {e}") from None
    if not isinstance(spec, dict) or not isinstance(spec.get("params"), dict) or not spec.get("out"):
        raise InputError(source, 'a run spec is {"params": {...}, "out": DIR, "resume": false}')
    unknown = sorted(set(spec) - {"params", "out", "resume"})
    if unknown:
        raise InputError(source, f"unknown key(s) in the run spec: {', '.join(unknown)}")
    return {"params": spec["params"], "out": str(spec["out"]), "resume": bool(spec.get("resume", False))}


def run_spec(spec: "dict | str | os.PathLike", *, stream=None, argv: list[str] | None = None) -> int:
    """Run a spec; returns the exit status (never raises for a failed run).

    Parameters
    ----------
    spec
        The spec, or the path of its JSON file.
    stream
        Where the progress and error lines go (default ``sys.stderr``).
    argv
        The command to record as the manifest's ``command``.
    """
    from jamanalysis.runs.params import RunParams
    from jamanalysis.runs.runner import run, sigterm_as_interrupt

    stream = sys.stderr if stream is None else stream

    def say(line: str) -> None:
        print(f"{PROG}: {line}", file=stream, flush=True)

    logged = []  # error events the runner sent

    def seen(event: dict) -> None:
        if event.get("kind") == "error":
            logged.append(event)

    out = None
    try:
        spec = load_spec(spec)
        out = Path(spec["out"])
        params = RunParams.from_mapping(spec["params"])
        with sigterm_as_interrupt():
            # lock_wait: a run lock still held when a sweep starts this run is most likely that
            # of the worker of a killed sweep, ending (it gets SIGTERM as its sweep dies)
            run(params, out, resume=spec["resume"], progress=say, events=seen, argv=argv, lock_wait=15.0)
    except BaseException as e:
        if isinstance(e, (SystemExit, GeneratorExit)):
            raise
        code = exit_code(e)
        say("interrupted" if isinstance(e, KeyboardInterrupt) else f"error: {e}")
        if not logged and out is not None and out.is_dir():
            try:
                append_event(out / "events.jsonl", error_event(e))
            except OSError:
                pass
        return code
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m jamanalysis.runs.worker SPEC.json``."""
    args = sys.argv[1:] if argv is None else list(argv)
    if len(args) != 1 or args[0].startswith("-"):
        print("usage: python -m jamanalysis.runs.worker SPEC.json", file=sys.stderr)
        return 2
    tune_allocator()
    return run_spec(args[0], argv=["python", "-m", "jamanalysis.runs.worker", args[0]])


if __name__ == "__main__":
    sys.exit(main())
