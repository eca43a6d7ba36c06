"""The reference engine: the paper's contact model and barostat in Numba.

* :mod:`.geometry`, :mod:`.neighbors`, :mod:`.forces`, :mod:`.barostat`, :mod:`.integrate` —
  the Numba kernels (cell geometry, neighbour lists, contact forces, the barostat's
  scalar updates, time integration);
* :mod:`.engine` — :class:`~.engine.Engine`, particles + cell + barostat + list;
* :mod:`.lmpio` — LAMMPS-format dumps, logs and data files;
* :mod:`.stage` — one protocol stage as a program (``python -m jamanalysis.backends.reference``);
* :mod:`.strain`, :mod:`.probe` — strain probes of a state (the affine step of the tangential
  histories, the quench at fixed cell; ``python -m jamanalysis.backends.reference.probe``);
* :mod:`.backend` — the ``reference`` backend of ``jamanalyze run``.

See ``docs/reference-engine.md``.
"""

import os as _os

# Numba picks its threading layer at the first parallel loop, TBB first when a libtbb is
# installed (other packages pull it in, e.g. Debian's liggghts). A step of this engine is
# several short parallel loops, and each costs ~15 µs to launch on TBB against ~2 µs on
# OpenMP (100 µs on numba's own workqueue): 2 threads on TBB ran the N = 2000 benchmark
# 4x slower than 1 thread. Prefer OpenMP unless the user chose a layer.
if not (_os.environ.get("NUMBA_THREADING_LAYER") or _os.environ.get("NUMBA_THREADING_LAYER_PRIORITY")):
    import numba as _numba

    _numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


def _drop_stale_kernel_caches(here=None) -> None:
    """Keep the kernels' Numba caches only while every kernel source is unchanged.

    Numba validates a cached function against its own source file only, yet the cache of a
    kernel holds the compiled code of the kernels it calls from the other kernel modules:
    after an edit of ``forces.py`` the cached ``integrate.advance`` would keep the old pair
    loop. A stamp of the kernel sources' contents beside the caches (``__pycache__/
    kernels.stamp``) tells; on a mismatch the kernels' cache files are removed (they are
    rebuilt on first use, ~15 s). An install whose ``__pycache__`` is not writable never
    changes its sources, and Numba caches it elsewhere: nothing to do then.
    """
    import hashlib
    from pathlib import Path

    here = Path(__file__).parent if here is None else Path(here)
    # strain.py (the probes' kernels) calls the others; a folder without it stamps the rest
    modules = tuple(m for m in ("geometry", "neighbors", "forces", "barostat", "integrate", "strain")
                    if m != "strain" or (here / "strain.py").exists())
    try:
        digest = hashlib.sha256(b"".join((here / f"{m}.py").read_bytes() for m in modules)).hexdigest()
    except OSError:
        return
    cache = here / "__pycache__"
    stamp = cache / "kernels.stamp"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for m in modules:
            for f in cache.glob(f"{m}.*.nb[ic]"):
                f.unlink()
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass


_drop_stale_kernel_caches()
