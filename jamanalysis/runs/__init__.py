"""Runs and sweeps (application layer).

* :mod:`~jamanalysis.runs.params`: :class:`RunParams`, every parameter of a run, checked;
* :mod:`~jamanalysis.runs.rundir`: the run directory (layout, format, status);
* :mod:`~jamanalysis.runs.locks`: one writer per run or sweep directory (``run.lock``, ``sweep.lock``);
* :mod:`~jamanalysis.runs.integrity`: checksums of completed stages' files, checks before a resume;
* :mod:`~jamanalysis.runs.events`: a run's structured progress and errors (``events.jsonl``);
* :mod:`~jamanalysis.runs.runner`: runs a protocol's stages on a backend into a run directory;
* :mod:`~jamanalysis.runs.worker`: one run from a JSON spec, as a process;
* :mod:`~jamanalysis.runs.ensemble`: per-run records and their statistics over seeds;
* :mod:`~jamanalysis.runs.sweep`: sweeps of runs over parameters × seeds (one product, or a union
  of ``[[block]]`` products).
"""
