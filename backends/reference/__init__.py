"""The reference engine: the paper's contact model and barostat in Numba.

* :mod:`.kernels` — the Numba kernels (forces, neighbour lists, integration);
* :mod:`.engine` — :class:`~.engine.Engine`, particles + cell + barostat + list;
* :mod:`.lmpio` — LAMMPS-format dumps, logs and data files;
* :mod:`.stage` — one protocol stage as a program (``python -m backends.reference``);
* :mod:`.backend` — the ``reference`` backend of ``jamanalyze run``.

See ``docs/reference-engine.md``.
"""
