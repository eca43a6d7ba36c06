"""Per-particle contact quantities: stress × volume as LAMMPS's ``compute stress/atom NULL
pair``, the largest force mobilization of each particle's contacts, and the table of
``jamanalyze analyze --per-particle``.

Per-particle stress: each contact (i, j) gives each of its two particles half of its
virial, and LAMMPS reports the negative,

    S_i,αβ = −(1/2) Σ_{contacts c of i} r_ij,α F_ij,β

with r_ij = r_i − r_j and F_ij the total force on i from j (the product is the same seen
from j). Units are pressure × volume (LAMMPS's convention: compressive stress negative),
components in LAMMPS order xx, yy, zz, xy, xz, yz (xy = −(1/2) Σ r_x F_y). Summed over the
particles, S = −V P with P the contact pressure tensor of the record.
"""

from __future__ import annotations

import numpy as np

from .contacts import Contacts
from .frame import Frame
from .io.write import box_bounds, custom_dump_frame, general_box_bounds

__all__ = ["STRESS_COLUMNS", "PER_PARTICLE_COLUMNS", "stress_per_particle", "xi_max_per_particle",
           "per_particle_table", "per_particle_csv", "per_particle_dump_frame"]

#: The stress columns of the per-particle table, in LAMMPS's ``stress/atom`` order.
STRESS_COLUMNS = ("sxx", "syy", "szz", "sxy", "sxz", "syz")
#: The columns of :func:`per_particle_table`, in order.
PER_PARTICLE_COLUMNS = ("z", "rattler", "xi_max") + STRESS_COLUMNS
_ROWS = (0, 1, 2, 0, 0, 1)
_COLS = (0, 1, 2, 1, 2, 2)


def stress_per_particle(n: int, contacts: Contacts) -> np.ndarray:
    """(n, 6) per-particle stress × volume, LAMMPS ``compute stress/atom NULL pair``.

    Raises
    ------
    ValueError
        The contacts carry no forces.
    """
    f = contacts.forces
    r = contacts.rij
    out = np.zeros((n, 6))
    for k, (a, b) in enumerate(zip(_ROWS, _COLS)):
        w = -0.5 * r[:, a] * f[:, b]
        out[:, k] = np.bincount(contacts.i, w, minlength=n) + np.bincount(contacts.j, w, minlength=n)
    return out


def xi_max_per_particle(n: int, contacts: Contacts, mu: float) -> np.ndarray:
    """(n,) the largest ξ = |F_t| / (μ |F_n|) over each particle's contacts (0 for a contact
    with F_n = 0, as in the mobilization histogram; 0 for a particle without contacts).

    Raises
    ------
    ValueError
        The contacts carry no forces.
    """
    if not contacts.has_forces:
        raise ValueError("these contacts carry no forces")
    cap = mu * np.abs(contacts.fn)
    ft = contacts.ft_magnitude
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = np.where(cap > 0, ft / cap, 0.0)
    out = np.zeros(n)
    np.maximum.at(out, contacts.i, xi)
    np.maximum.at(out, contacts.j, xi)
    return out


def per_particle_table(frame: Frame, contacts: Contacts, z: np.ndarray, rattler: np.ndarray,
                       mu: float | None) -> dict[str, np.ndarray | None]:
    """The columns of :data:`PER_PARTICLE_COLUMNS` for one frame, in the frame's order.

    Parameters
    ----------
    z, rattler
        (N,) contacts per particle and rattler flags (:attr:`jamanalysis.Packing.z`,
        :attr:`jamanalysis.Packing.rattler`).
    mu
        μ_s for ``xi_max`` (None: ``xi_max`` is None).

    Returns
    -------
    dict
        ``z`` (int), ``rattler`` (0/1), ``xi_max`` (None without forces or μ_s) and the
        :data:`STRESS_COLUMNS` (None without forces).
    """
    n = frame.n
    table: dict[str, np.ndarray | None] = {"z": np.asarray(z, dtype=np.int64),
                                           "rattler": np.asarray(rattler).astype(np.int64)}
    forces = contacts.has_forces
    table["xi_max"] = xi_max_per_particle(n, contacts, mu) if forces and mu is not None and mu > 0 else None
    s = stress_per_particle(n, contacts) if forces else None
    for k, name in enumerate(STRESS_COLUMNS):
        table[name] = None if s is None else s[:, k]
    return table


def _cell(v) -> str:
    return "" if v is None else repr(float(v))


def per_particle_csv(tables, multi: bool) -> str:
    """The CSV of ``--per-particle OUT.csv``: ``id`` and :data:`PER_PARTICLE_COLUMNS`
    (``timestep`` first when ``multi``), a row per particle in the frame's order; a column
    without values (no forces, no μ_s) has empty cells. Floats are written with 17
    significant digits (they read back exactly).

    Parameters
    ----------
    tables
        (frame, :func:`per_particle_table`) per frame.
    multi
        Whether to lead with a ``timestep`` column (``--frame all``).
    """
    head = ("timestep,id," if multi else "id,") + ",".join(PER_PARTICLE_COLUMNS) + "\n"
    out = [head]
    for frame, table in tables:
        cols = [frame.ids.tolist()]
        for name in PER_PARTICLE_COLUMNS:
            v = table[name]
            if v is None:
                cols.append([""] * frame.n)
            elif v.dtype.kind in "iub":
                cols.append(v.tolist())
            else:
                cols.append([repr(a) for a in v.astype(np.float64).tolist()])
        prefix = f"{frame.timestep}," if multi else ""
        out.extend(prefix + ",".join(map(str, row)) + "\n" for row in zip(*cols))
    return "".join(out)


def per_particle_dump_frame(frame: Frame, table: dict) -> str:
    """One frame of the LAMMPS dump of ``--per-particle OUT.dump``: ``id type x y z radius
    contacts rattler xi_max sxx syy szz sxy sxz syz`` (``contacts`` is z, the number of
    contacts; a column without values is left out), rows sorted by id, the cell as LAMMPS
    writes it (OVITO and LAMMPS's ``read_dump`` read the file)."""
    box = frame.box
    h = box.h
    if np.any(np.tril(h, -1) != 0) or np.any(np.diag(h) <= 0):
        bounds = general_box_bounds(h, box.origin, box.boundary)
    else:
        lo = box.origin
        hi = lo + np.diag(h)
        bounds = box_bounds(lo, hi, tuple(box.tilts) if box.is_triclinic else None, box.boundary)
    order = np.argsort(frame.ids, kind="stable")
    types = np.ones(frame.n, dtype=np.int64) if frame.types is None else np.asarray(frame.types).astype(np.int64)
    x = frame.positions
    columns = ["id", "type", "x", "y", "z", "radius"]
    values = [frame.ids, types, x[:, 0], x[:, 1], x[:, 2], frame.radii]
    for name in PER_PARTICLE_COLUMNS:
        if table[name] is not None:
            columns.append("contacts" if name == "z" else name)
            values.append(table[name])
    return custom_dump_frame(timestep=frame.timestep, bounds=bounds, columns=columns,
                             values=[np.asarray(v)[order] for v in values])
