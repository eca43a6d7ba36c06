"""jamanalysis: analysis of stress-controlled packings of frictional spheres.

Reads LAMMPS-format dumps from any engine and reports how a packing is built: φ and Z
without rattlers, rattler fraction, tangential-force mobilization, f_slide and stress
tensors (after Santos et al. 2024, Front. Soft Matter 3:1326756).
"""

__version__ = "0.1.0"

from .box import Box
from .errors import InputError, BackendError, JamError
from .frame import Frame
from .io import DumpReader, LocalDumpReader, LocalFrame, read_frame, read_log, read_thermo_csv, ThermoRun
from .contacts import Contacts, contacts_from_positions, contacts_from_local
from .analysis import (Packing, Rattlers, analyze, remove_rattlers, packing_fraction, coordination,
                       mobilization, contact_pressure_tensor, kinetic_pressure_tensor, RattlerCascadeWarning)
from .pipeline import iter_frames

__all__ = [
    "Box", "Frame", "InputError", "BackendError", "JamError", "DumpReader", "LocalDumpReader",
    "LocalFrame", "read_frame", "read_log", "read_thermo_csv", "ThermoRun", "Contacts",
    "contacts_from_positions", "contacts_from_local", "Packing", "Rattlers", "analyze",
    "remove_rattlers", "packing_fraction", "coordination", "mobilization",
    "contact_pressure_tensor", "kinetic_pressure_tensor", "RattlerCascadeWarning", "iter_frames",
]
