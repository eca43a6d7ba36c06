"""jamanalysis: analysis of stress-controlled packings of frictional spheres.

Reads LAMMPS-format dumps from any engine and reports how a packing is built: φ and Z
without rattlers, rattler fraction, tangential-force mobilization, f_slide and stress
tensors (after Santos et al. 2024, Front. Soft Matter 3:1326756).

The public names below are imported on first use (PEP 562), so that commands which need
only part of the package (``jamanalyze run`` before its engine starts, ``--help``) do not
pay for pandas and scipy up front.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_WHERE = {
    "Box": "box",
    "InputError": "errors", "BackendError": "errors", "JamError": "errors",
    "Frame": "frame",
    "DumpReader": "io", "LocalDumpReader": "io", "LocalFrame": "io", "read_frame": "io",
    "read_log": "io", "read_thermo_csv": "io", "ThermoRun": "io",
    "Contacts": "contacts", "contacts_from_positions": "contacts", "contacts_from_local": "contacts",
    "Packing": "analysis", "Rattlers": "analysis", "analyze": "analysis", "remove_rattlers": "analysis",
    "packing_fraction": "analysis", "coordination": "analysis", "mobilization": "analysis",
    "contact_pressure_tensor": "analysis", "kinetic_pressure_tensor": "analysis",
    "RattlerCascadeWarning": "analysis",
    "iter_frames": "pipeline",
}

__all__ = list(_WHERE)


def __getattr__(name: str):
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module 'jamanalysis' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
