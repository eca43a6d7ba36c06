"""Readers for LAMMPS (and LIGGGHTS) output: atom dumps, local contact dumps, logs, thermo."""

from .dump import DumpReader, LocalDumpReader, LocalFrame, read_frame, CONTACT_ROLES, DEFAULT_CONTACT_LAYOUT
from .thermo import read_log, read_thermo_csv, ThermoRun

__all__ = [
    "DumpReader", "LocalDumpReader", "LocalFrame", "read_frame", "CONTACT_ROLES",
    "DEFAULT_CONTACT_LAYOUT", "read_log", "read_thermo_csv", "ThermoRun",
]
