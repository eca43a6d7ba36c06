"""Packing analyses: rattlers, φ, Z, force mobilization, pressure tensors; the record also
carries the fabric tensors of :mod:`jamanalysis.fabric`.

Pure numpy functions underneath, small compute objects on top (parameters in
``__init__``, data in ``compute(frame, contacts)`` returning ``self``, results as
read-only properties).

Rattlers are found by one of the named rules of :data:`RATTLER_RULES` (``kcore``, the
paper's iterated rule, by default; ``one-round``, ``two-round``, ``backbone``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from ._cores import native_kernels
from .contacts import Contacts, contacts_from_positions, thin_cell
from .errors import ParameterError
from .fabric import fabric_records
from .frame import Frame

__all__ = [
    "remove_rattlers", "default_min_contacts", "packing_fraction", "coordination",
    "mobilization", "contact_pressure_tensor", "kinetic_pressure_tensor",
    "Rattlers", "Packing", "analyze", "RattlerCascadeWarning", "CASCADE_FRACTION",
    "FRICTIONAL_MU", "TENSOR_KEYS", "RattlerRule", "RATTLER_RULES", "DEFAULT_RATTLER_RULE",
    "BACKBONE_FORCE_FRACTION", "BACKBONE_MIN_CONTACTS", "rattler_rule", "kcore_rattlers",
    "one_round_rattlers", "two_round_rattlers", "backbone_rattlers",
]

#: μ_s above which a packing counts as frictional for the default rattler rule (the paper).
FRICTIONAL_MU = 0.01
#: Rattler fraction above which the iterative removal is reported as a cascade. The paper
#: finds 0.1 %–10 % rattlers in its frictional packings; removing more than half of the
#: particles means the rule has eaten the packing (e.g. frictionless near jamming, z_min = 6).
CASCADE_FRACTION = 0.5
#: Order of the six tensor components (LAMMPS ``compute pressure`` order).
TENSOR_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")
_TENSOR_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


class RattlerCascadeWarning(UserWarning):
    """The iterative rattler rule removed (almost) every particle.

    Issued by :meth:`Packing.compute` and :func:`analyze` unless they are given
    ``warn=False``; the record says the same either way (``rattler_cascade`` and a note,
    :attr:`Packing.cascade_note`), for callers that report it themselves.
    """


def default_min_contacts(mu: float | None) -> int:
    """The paper's z_min: 4 for frictional (μ_s > 0.01) packings, 6 for frictionless."""
    if mu is None:
        return 4
    return 4 if mu > FRICTIONAL_MU else 6


def _peel(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int,
          max_rounds: int | None) -> tuple[np.ndarray, int]:
    """Remove every particle with fewer than ``min_contacts`` contacts among the remaining
    ones, all at once, recount, repeat: until nothing changes or after ``max_rounds``
    rounds (``None``: no limit). Returns the rattler mask and the rounds that removed
    something."""
    ii, jj = np.asarray(i), np.asarray(j)
    if n and ii.size:
        native = native_kernels()
        if native is not None:  # the same rounds, in one pass over an adjacency list
            keep = np.empty(n, dtype=np.uint8)
            rounds = native.peel(n, np.ascontiguousarray(ii, dtype=np.int64),
                                 np.ascontiguousarray(jj, dtype=np.int64), int(min_contacts),
                                 -1 if max_rounds is None else int(max_rounds), keep)
            return keep == 0, rounds
    return _peel_numpy(n, ii, jj, min_contacts, max_rounds)


def _peel_numpy(n: int, ii: np.ndarray, jj: np.ndarray, min_contacts: int,
                max_rounds: int | None) -> tuple[np.ndarray, int]:
    """:func:`_peel` vectorised with numpy (the path without compiled kernels)."""
    rattler = np.zeros(n, dtype=bool)
    z = np.bincount(ii, minlength=n) + np.bincount(jj, minlength=n)
    rounds = 0
    while max_rounds is None or rounds < max_rounds:
        new = (z < min_contacts) & ~rattler
        if not new.any():
            break
        rattler |= new
        rounds += 1
        gone = new[ii] | new[jj]
        # the contacts of this round's rattlers no longer count for anyone
        z -= np.bincount(ii[gone], minlength=n) + np.bincount(jj[gone], minlength=n)
        ii, jj = ii[~gone], jj[~gone]
    return rattler, rounds


def remove_rattlers(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int) -> tuple[np.ndarray, int]:
    """Iterative rattler removal (the ``kcore`` rule).

    A particle with fewer than ``min_contacts`` contacts among the remaining particles is
    a rattler; all such particles are removed at once, counts are recomputed, and this is
    repeated until nothing changes (the result is the same set as LAMMPS's
    ``compute rattlers/atom``: the largest subnetwork in which every particle has at least
    ``min_contacts`` contacts).

    Returns
    -------
    rattler
        (n,) bool.
    rounds
        Number of removal rounds that removed something.
    """
    return _peel(n, i, j, min_contacts, None)


def kcore_rattlers(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int,
                   fn: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Rule ``kcore``: :func:`remove_rattlers` (iterated until nothing changes; ``fn``
    unused). Non-rattlers are the ``min_contacts``-core of the contact network, the set of
    LAMMPS's ``compute rattlers/atom radius K`` with K = ``min_contacts``."""
    return _peel(n, i, j, min_contacts, None)


def one_round_rattlers(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int,
                       fn: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Rule ``one-round``: a rattler is a particle with z_i < ``min_contacts`` contacts
    among all particles; no recount (``fn`` unused)."""
    return _peel(n, i, j, min_contacts, 1)


def two_round_rattlers(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int,
                       fn: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Rule ``two-round``: the rattlers of ``one-round``, then, with their contacts
    removed, the particles left with fewer than ``min_contacts`` contacts among the
    remaining ones; then stop (``fn`` unused)."""
    return _peel(n, i, j, min_contacts, 2)


#: Rule ``backbone``: a contact is load-bearing when its normal force exceeds this
#: fraction of the mean |F_n| over the frame's contacts. Measured on LAMMPS packings
#: (method I, μ_s = 0.2, N = 1000, P = 1e-2 and 1e-3): the smallest contact force is
#: 1e-4 to 8e-4 of the mean, and the backbone's rattlers are the same set for every
#: threshold from 1e-8 to 1e-4; 1e-6 only drops contacts whose force is round-off (or a
#: damping force cancelling the elastic one in a moving packing).
BACKBONE_FORCE_FRACTION = 1e-6
#: Rule ``backbone``: the fewest load-bearing contacts of a force-carrying particle. One
#: contact force alone cannot be balanced; two can, equal and opposite along the chord
#: between the contact points (off the centre only with friction).
BACKBONE_MIN_CONTACTS = 2


def backbone_rattlers(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int,
                      fn: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Rule ``backbone``: the particles that carry no load (after Agnolin & Roux 2007,
    whose rattlers are the particles outside the force-carrying network).

    Definition: a contact is *load-bearing* when F_n > τ ⟨|F_n|⟩, with F_n the signed
    normal force (repulsive positive, damping included), ⟨|F_n|⟩ its mean magnitude over
    all contacts of the frame and τ = :data:`BACKBONE_FORCE_FRACTION`. A particle is a
    rattler when it has fewer than :data:`BACKBONE_MIN_CONTACTS` (2) load-bearing contacts
    with non-rattlers; removal is iterated until nothing changes (the 2-core of the
    load-bearing network). ``min_contacts`` is not used: 2 is the fewest contacts that can
    balance non-zero forces. Contacts are overlaps and a Hookean overlap carries
    k_n δ > 0, so in a static packing this is close to the 2-core of the contact network.

    Parameters
    ----------
    fn
        (M,) normal force per contact; required.

    Raises
    ------
    ValueError
        ``fn`` is None (contacts from positions carry no forces: :class:`Rattlers` then
        applies the rule's geometric fallback, ``kcore``).
    """
    if fn is None:
        raise ValueError("the backbone rule needs contact forces")
    fn = np.asarray(fn, dtype=float)
    scale = float(np.mean(np.abs(fn))) if fn.size else 0.0
    loaded = fn > BACKBONE_FORCE_FRACTION * scale
    return _peel(n, np.asarray(i)[loaded], np.asarray(j)[loaded], BACKBONE_MIN_CONTACTS, None)


@dataclass(frozen=True)
class RattlerRule:
    """A named rattler rule of :data:`RATTLER_RULES`.

    Attributes
    ----------
    name
        Its name (``--rattlers NAME``, the record's ``rattler_rule``).
    function
        ``function(n, i, j, min_contacts, fn) -> (mask, rounds)``: pure, O(N + contacts).
    needs_forces
        Whether it reads the contact forces ``fn``.
    fallback
        The rule applied instead when the contacts carry no forces (``None`` if it needs
        none).
    """

    name: str
    function: Callable[..., tuple[np.ndarray, int]]
    needs_forces: bool = False
    fallback: str | None = None

    def describe(self, min_contacts: int) -> str:
        """The rule in a few words, as the notes say it (``z_i < 4``)."""
        if self.name == "backbone":
            return (f"backbone (fewer than {BACKBONE_MIN_CONTACTS} contacts with "
                    f"F_n > {BACKBONE_FORCE_FRACTION:g} <|F_n|>)")
        extra = {"kcore": "", "one-round": " (one round)", "two-round": " (two rounds)"}[self.name]
        return f"z_i < {min_contacts}{extra}"


#: The rattler rules by name (fixed). ``kcore`` is the paper's rule and the default.
RATTLER_RULES: Mapping[str, RattlerRule] = MappingProxyType({
    "kcore": RattlerRule("kcore", kcore_rattlers),
    "one-round": RattlerRule("one-round", one_round_rattlers),
    "two-round": RattlerRule("two-round", two_round_rattlers),
    "backbone": RattlerRule("backbone", backbone_rattlers, needs_forces=True, fallback="kcore"),
})
DEFAULT_RATTLER_RULE = "kcore"


def rattler_rule(name: str) -> RattlerRule:
    """The rule called ``name``.

    Raises
    ------
    ParameterError
        ``rattlers``: an unknown name.
    """
    rule = RATTLER_RULES.get(name) if isinstance(name, str) else None
    if rule is None:
        raise ParameterError("rattlers", f"unknown rule {name!r} (choose from {', '.join(RATTLER_RULES)})")
    return rule


def packing_fraction(radii: np.ndarray, volume: float, mask: np.ndarray | None = None) -> float:
    """φ = Σ (4/3) π R³ / V over the particles selected by ``mask`` (all if None)."""
    r = radii if mask is None else radii[mask]
    return float((4.0 / 3.0) * np.pi * np.sum(r ** 3) / volume)


def coordination(n_contacts: int, n_particles: int) -> float:
    """Z = 2 N_c / N (NaN for no particles)."""
    return float(2.0 * n_contacts / n_particles) if n_particles else float("nan")


def mobilization(fn: np.ndarray, ft_mag: np.ndarray, mu: float, bins: int | None = None,
                 slide_tol: float = 0.01) -> dict:
    """Tangential force mobilization ξ = F_s / (μ_s F_n) per contact, and its histogram.

    F_n is the magnitude of the normal force with its damping part, as in LAMMPS's Coulomb
    cap, so ξ ≤ 1 up to rounding; values above 1 are clipped into the last bin.

    The bins are ``bins`` equal bins on [0, 1 − ``slide_tol``) and one last bin
    [1 − ``slide_tol``, 1], the f_slide band, so that the last bin's ``p`` equals
    ``f_slide``. The default makes them about 0.01 wide: with ``slide_tol`` = 0.01 that is 100
    bins of 0.01, the last one [0.99, 1]; with 0.05, 95 bins of 0.01 below [0.95, 1].
    With ``slide_tol`` = 0 the last bin is the single value ξ = 1.

    Parameters
    ----------
    fn, ft_mag
        Normal force (signed; its magnitude is used) and tangential force magnitude per
        contact.
    mu
        Sliding friction coefficient μ_s.
    bins
        Number of equal bins below the f_slide band (default: round((1 − slide_tol) / 0.01),
        at least 1).
    slide_tol
        A contact slides when ξ ≥ 1 − ``slide_tol``; in [0, 1).

    Returns
    -------
    dict
        ``edges`` (``bins`` + 2 increasing values from 0 to 1), ``p`` (the probability per
        bin, summing to 1; NaN without contacts), ``f_slide`` (the fraction with
        ξ ≥ 1 − ``slide_tol``) and ``xi`` (the values, unclipped).
    """
    if not 0.0 <= slide_tol < 1.0:
        raise ParameterError("slide_tol", f"must be in [0, 1), not {slide_tol!r}")
    if bins is None:
        bins = max(1, round((1.0 - slide_tol) / 0.01))
    elif int(bins) != bins or bins < 1:
        raise ParameterError("bins", f"must be a positive integer, not {bins!r}")
    # linspace ends exactly at its stop, so the band's lower edge is the f_slide threshold
    # bit for bit and the last bin counts exactly the contacts f_slide counts
    edges = np.append(np.linspace(0.0, 1.0 - slide_tol, int(bins) + 1), 1.0)
    if fn.size == 0:
        return {"edges": edges.tolist(), "p": [float("nan")] * (edges.size - 1), "f_slide": float("nan"),
                "xi": np.zeros(0)}
    cap = mu * np.abs(fn)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = np.where(cap > 0, ft_mag / cap, 0.0)
    counts, _ = np.histogram(np.clip(xi, 0.0, 1.0), bins=edges)
    p = counts / counts.sum()
    f_slide = float(np.mean(xi >= 1.0 - slide_tol))
    return {"edges": edges.tolist(), "p": p.tolist(), "f_slide": f_slide, "xi": xi}


def contact_pressure_tensor(rij: np.ndarray, forces: np.ndarray, volume: float) -> np.ndarray:
    """(3, 3) contact part of the pressure tensor, P_αβ = (1/V) Σ r_ij,α F_ij,β.

    r_ij = r_i − r_j and F_ij is the force on i from j: LAMMPS's virial convention
    (compressive positive). Index order matters: the tensor need not be symmetric.
    """
    return np.einsum("ka,kb->ab", rij, forces) / volume


def kinetic_pressure_tensor(masses: np.ndarray, velocities: np.ndarray, volume: float) -> np.ndarray:
    """(3, 3) kinetic part of the pressure tensor, (1/V) Σ m v_α v_β."""
    return np.einsum("k,ka,kb->ab", masses, velocities, velocities) / volume


def tensor_dict(t: np.ndarray | None) -> dict | None:
    """The six components of a (3, 3) tensor in LAMMPS order, as a dict."""
    if t is None:
        return None
    return {k: float(t[a, b]) for k, (a, b) in zip(TENSOR_KEYS, _TENSOR_INDEX)}


class Rattlers:
    """Rattlers by a named rule of :data:`RATTLER_RULES` (default ``kcore``, the paper's
    iterated rule: :func:`remove_rattlers`).

    Parameters
    ----------
    min_contacts
        z_min; ``None`` takes the paper's default from ``mu``.
    mu
        Friction coefficient, used only for the default z_min.
    rule
        The rule's name. A rule that needs forces, given contacts without them (from
        positions), applies its fallback instead: :attr:`rule_used` says which.

    Raises
    ------
    ParameterError
        ``rattlers``: an unknown rule.
    """

    def __init__(self, min_contacts: int | None = None, mu: float | None = None,
                 rule: str = DEFAULT_RATTLER_RULE):
        self.min_contacts = default_min_contacts(mu) if min_contacts is None else int(min_contacts)
        self.rule = rattler_rule(rule).name
        self.rule_used = self.rule
        self._mask = None
        self._rounds = 0

    def compute(self, frame: Frame, contacts: Contacts) -> "Rattlers":
        rule = RATTLER_RULES[self.rule]
        if rule.needs_forces and not contacts.has_forces:
            rule = RATTLER_RULES[rule.fallback]
        self.rule_used = rule.name
        self._mask, self._rounds = rule.function(frame.n, contacts.i, contacts.j, self.min_contacts,
                                                 contacts.fn if rule.needs_forces else None)
        return self

    @property
    def mask(self) -> np.ndarray:
        """(N,) bool: rattler flags, in the frame's order."""
        return self._mask

    @property
    def n_rattlers(self) -> int:
        """int: number of rattlers."""
        return int(self._mask.sum())

    @property
    def rounds(self) -> int:
        """int: removal rounds that removed something."""
        return self._rounds

    @property
    def fraction(self) -> float:
        """float: rattler fraction."""
        return float(self._mask.mean())

    @property
    def cascade(self) -> bool:
        """bool: whether the rule removed more than :data:`CASCADE_FRACTION` of the particles."""
        return self.fraction > CASCADE_FRACTION


@dataclass
class _Result:
    record: dict
    z: np.ndarray
    rattler: np.ndarray
    xi: np.ndarray | None
    cascade_note: str | None
    thin_cell_note: str | None = None


class Packing:
    """Full analysis of one frame: the fields of ``jamanalyze analyze``.

    Parameters
    ----------
    mu
        Friction coefficient μ_s (needed for mobilization and f_slide; also sets the
        default z_min).
    min_contacts
        Override of z_min.
    slide_tol
        Tolerance of f_slide (ξ ≥ 1 − tol).
    bins
        Number of equal mobilization bins on [0, 1 − slide_tol) below the f_slide band
        (default: about 0.01 wide, see :func:`mobilization`).
    rattlers
        The rattler rule, a name of :data:`RATTLER_RULES` (default ``kcore``); the record
        names the rule applied (``rattler_rule``). ``backbone`` without contact forces
        applies ``kcore`` and says so in a note.
    warn
        Whether :meth:`compute` issues a :class:`RattlerCascadeWarning` on a rattler
        cascade. The record reports a cascade either way (``rattler_cascade`` and
        :attr:`cascade_note`, also the first of the record's ``notes``): callers that report it
        themselves pass ``warn=False`` rather than filter warnings.

    Examples
    --------
    >>> from jamanalysis import read_frame, Packing          # doctest: +SKIP
    >>> p = Packing(mu=0.2).compute(read_frame("atoms.dump"))
    >>> p.phi, p.Z
    """

    def __init__(self, mu: float | None = None, min_contacts: int | None = None,
                 slide_tol: float = 0.01, bins: int | None = None, *, rattlers: str = DEFAULT_RATTLER_RULE,
                 warn: bool = True):
        if mu is not None and mu < 0:
            raise ValueError("mu must be non-negative")
        if min_contacts is not None and min_contacts < 0:
            raise ValueError("min_contacts must be non-negative")
        if not 0 <= slide_tol < 1:
            raise ValueError("slide_tol must be in [0, 1)")
        self.rattlers = rattler_rule(rattlers).name
        self.mu = mu
        self.min_contacts = min_contacts
        self.slide_tol = slide_tol
        self.bins = bins
        self.warn = bool(warn)
        self._r: _Result | None = None

    def compute(self, frame: Frame, contacts: Contacts | None = None) -> "Packing":
        """Analyse ``frame``; contacts from positions when ``contacts`` is None.

        Warns
        -----
        RattlerCascadeWarning
            The rattler rule removed more than :data:`CASCADE_FRACTION` of the particles
            (unless ``warn=False``).
        """
        self._r = _analyze(frame, contacts, self.mu, self.min_contacts, self.slide_tol, self.bins,
                           self.rattlers)
        if self.warn and self._r.cascade_note is not None:
            warnings.warn(self._r.cascade_note, RattlerCascadeWarning, stacklevel=2)
        return self

    def _get(self):
        if self._r is None:
            raise RuntimeError("call compute() first")
        return self._r

    @property
    def record(self) -> dict:
        """dict: every field of the analysis (JSON-ready)."""
        return self._get().record

    @property
    def z(self) -> np.ndarray:
        """(N,) int: contacts per particle among all particles."""
        return self._get().z

    @property
    def rattler(self) -> np.ndarray:
        """(N,) bool: rattler flags."""
        return self._get().rattler

    @property
    def mobilization_values(self) -> np.ndarray | None:
        """(M_backbone,) float: ξ per backbone contact, or None without forces or μ."""
        return self._get().xi

    def _field(self, key):
        return self._get().record[key]

    @property
    def phi(self) -> float | None:
        """float: packing fraction without rattlers (None if the rule removed everything)."""
        return self._field("phi")

    @property
    def phi_all(self) -> float:
        """float: packing fraction of all particles."""
        return self._field("phi_all")

    @property
    def Z(self) -> float | None:
        """float: coordination number of the backbone (None if empty)."""
        return self._field("Z")

    @property
    def Z_all(self) -> float:
        """float: coordination number over all particles."""
        return self._field("Z_all")

    @property
    def f_slide(self) -> float | None:
        """float: fraction of backbone contacts at the Coulomb cap (None without forces/μ)."""
        return self._field("f_slide")

    @property
    def rattler_cascade(self) -> bool:
        """bool: whether the rattler rule removed more than half of the particles."""
        return self._field("rattler_cascade")

    @property
    def cascade_note(self) -> str | None:
        """str | None: the note of the record's ``notes`` that describes the rattler
        cascade (the warning's text), or None without a cascade."""
        return self._get().cascade_note

    @property
    def thin_cell_note(self) -> str | None:
        """str | None: the note of the record's ``notes`` saying that the periodic cell is
        thinner than twice the largest contact distance (a pair may then touch through two
        images at once, and is counted once), or None for a cell wide enough."""
        return self._get().thin_cell_note

    @property
    def pressure_tensor(self) -> dict | None:
        """dict: contact pressure tensor components xx yy zz xy xz yz (None without forces)."""
        return self._field("pressure_tensor")


def _analyze(frame: Frame, contacts: Contacts | None, mu, min_contacts, slide_tol, bins,
             rattlers: str = DEFAULT_RATTLER_RULE) -> _Result:
    if contacts is None:
        contacts = contacts_from_positions(frame)
    n = frame.n
    vol = frame.box.volume
    if n == 0:
        return _empty_result(frame, contacts, mu)
    notes = []
    thin_note = _thin_cell_note(frame, contacts)
    if thin_note is not None:
        notes.append(thin_note)
    cascade_note = None
    if min_contacts is None:
        mu_eff = mu
        if mu_eff is None and contacts.has_forces and contacts.n:
            # infer friction from the forces: any tangential force means frictional
            frictional = bool(np.max(contacts.ft_magnitude) > 1e-12 * np.max(np.abs(contacts.fn)))
            mu_eff = 1.0 if frictional else 0.0
            notes.append("min_contacts inferred from the contact forces (" +
                         ("frictional" if frictional else "frictionless") + "); set mu to choose")
        elif mu_eff is None:
            notes.append("min_contacts = 4 assumed (frictional); set mu or min_contacts")
        zmin = default_min_contacts(mu_eff)
    else:
        zmin = int(min_contacts)
    rat = Rattlers(zmin, rule=rattlers).compute(frame, contacts)
    if rat.rule_used != rat.rule:
        notes.append(f"rattler rule {rat.rule} needs contact forces, which these contacts lack "
                     f"(contacts from positions): rattler rule {rat.rule_used} used instead")
    rule_text = RATTLER_RULES[rat.rule_used].describe(zmin)
    rattler = rat.mask
    z_all = contacts.counts(n)
    backbone_c = ~(rattler[contacts.i] | rattler[contacts.j])
    n_back = int((~rattler).sum())
    nc_back = int(backbone_c.sum())
    rec: dict = {
        "timestep": int(frame.timestep),
        "n_particles": n,
        "n_contacts": contacts.n,
        "n_rattlers": rat.n_rattlers,
        "rattler_fraction": rat.fraction,
        "rattler_cascade": rat.cascade,
        "rattler_rule": rat.rule_used,
        "phi": packing_fraction(frame.radii, vol, ~rattler) if n_back else None,
        "phi_all": packing_fraction(frame.radii, vol),
        "Z": coordination(nc_back, n_back) if n_back else None,
        "Z_all": coordination(contacts.n, n),
        "f_slide": None,
        "mobilization": None,
        "pressure": None,
        "pressure_tensor": None,
        "kinetic_pressure_tensor": None,
    }
    if rat.cascade:
        msg = (f"rattler cascade: the rule {rule_text} removed {rat.n_rattlers} of {n} particles "
               f"({100 * rat.fraction:.1f}%); phi and Z describe only what is left")
        if not n_back:
            msg = (f"rattler cascade: the rule {rule_text} removed every particle; phi and Z of the "
                   f"backbone are undefined (phi_all = {rec['phi_all']:.6g}, Z_all = {rec['Z_all']:.6g})")
        notes.insert(0, msg)  # a cascade's note is the record's first: readers of the JSON find it there
        cascade_note = msg
    xi = None
    if contacts.has_forces:
        pt = contact_pressure_tensor(contacts.rij, contacts.forces, vol)
        rec["pressure_tensor"] = tensor_dict(pt)
        if mu is not None and mu > 0:
            m = mobilization(contacts.fn[backbone_c], contacts.ft_magnitude[backbone_c], mu, bins, slide_tol)
            xi = m.pop("xi")
            rec["f_slide"] = m.pop("f_slide")
            rec["mobilization"] = m
        elif mu is None:
            notes.append("mobilization and f_slide need mu")
    kt = None
    if frame.velocities is not None:
        kt = kinetic_pressure_tensor(frame.masses_or_default(), frame.velocities, vol)
        rec["kinetic_pressure_tensor"] = tensor_dict(kt)
        if frame.masses is None:
            notes.append("no mass column: kinetic pressure uses m = d^3")
    if contacts.has_forces:
        total = pt + (kt if kt is not None else 0.0)
        rec["pressure"] = float(np.trace(total) / 3.0)
    # fabric tensors (LAMMPS compute fabric), all contacts and backbone: two vectorised
    # passes, 7-30 ms for the 9.4e4 contacts of a 25,600-particle frame (measured, quiet to
    # loaded 2-core machine; reading that frame takes 0.5-0.9 s)
    rec["fabric"], rec["fabric_backbone"] = fabric_records(contacts, backbone_c)
    rec["min_contacts"] = zmin
    rec["mu"] = mu
    rec["rattler_rounds"] = rat.rounds
    rec["volume"] = vol
    rec["precision"] = contacts.precision
    note = _precision_note(contacts.precision, n)
    if note is not None:
        notes.append(note)
    rec["notes"] = notes
    return _Result(rec, z_all, rattler, xi, cascade_note, thin_note)


def _precision_note(precision: dict | None, n: int) -> str | None:
    """The note on contacts that the written digits cannot decide, or None."""
    if not precision or not precision.get("ambiguous_pairs"):
        return None
    a = precision["ambiguous_pairs"]
    return (f"the dump's coordinates have {precision['digits']} significant digits (box bounds "
            f"{precision['box_digits']}): {a} pair(s) lie within that rounding of contact, so whether "
            f"they touch is not decided by the file; n_contacts may differ from the simulation's by up "
            f"to {a} and Z_all by up to {2 * a / n:.3g} (dump_modify format float %.17g writes every digit)")


def _empty_result(frame: Frame, contacts: Contacts, mu) -> _Result:
    """The record of a frame with no particles (LAMMPS writes one before a pour inserts
    any): its counts 0, every measured field null, and a note."""
    keys = ("timestep", "n_particles", "n_contacts", "n_rattlers", "rattler_fraction", "rattler_cascade",
            "rattler_rule", "phi", "phi_all", "Z", "Z_all", "f_slide", "mobilization", "pressure",
            "pressure_tensor", "kinetic_pressure_tensor", "fabric", "fabric_backbone", "min_contacts", "mu",
            "rattler_rounds", "volume", "precision", "notes")
    rec = dict.fromkeys(keys)
    rec.update(timestep=int(frame.timestep), n_particles=0, n_contacts=0, mu=mu, volume=frame.box.volume,
               precision=contacts.precision,
               notes=[f"timestep {int(frame.timestep)}: the frame has no particles; its measured fields are null"])
    e = np.zeros(0, dtype=bool)
    return _Result(rec, np.zeros(0, dtype=np.int64), e, None, None, None)


def _thin_cell_note(frame: Frame, contacts: Contacts) -> str | None:
    """The note on a periodic cell thinner than twice the largest contact distance, or None."""
    thin = thin_cell(frame.box, frame.radii)
    if thin is None:
        return None
    w, d = thin
    extra = contacts.extra_images
    if extra is None:
        found = "whether any pair here does is not known"
    elif extra == 0:
        found = "no pair here does"
    else:
        found = (f"{extra} such contact(s) through a further image (or of a particle with its own "
                 f"image) are left out of n_contacts, Z and every sum over contacts")
    return (f"periodic cell thinner than twice the largest contact distance (perpendicular width {w:.6g} "
            f"< 2 x {d:.6g}): a pair touching through two periodic images at once is counted once; {found}")


def analyze(frame: Frame, contacts: Contacts | None = None, *, mu: float | None = None,
            min_contacts: int | None = None, slide_tol: float = 0.01, bins: int | None = None,
            rattlers: str = DEFAULT_RATTLER_RULE, warn: bool = True) -> dict:
    """The ``jamanalyze analyze`` record of one frame (see :class:`Packing`).

    ``rattlers``: the rattler rule (a name of :data:`RATTLER_RULES`). ``warn=False``: no
    :class:`RattlerCascadeWarning`; a cascade is then reported only by the record
    (``rattler_cascade`` and its note).
    """
    p = Packing(mu, min_contacts, slide_tol, bins, rattlers=rattlers, warn=False).compute(frame, contacts)
    if warn and p.cascade_note is not None:
        warnings.warn(p.cascade_note, RattlerCascadeWarning, stacklevel=2)
    return p.record
