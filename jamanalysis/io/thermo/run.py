"""The thermo table type, :class:`ThermoRun`, and how its columns are built."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ...errors import InputError

__all__ = ["ThermoRun", "MissingColumnError"]

#: thermo_style keywords whose header name is not the keyword itself up to case.
_KEYWORD_HEADERS = {
    "pe": "PotEng", "ke": "KinEng", "etotal": "TotEng", "vol": "Volume", "evdwl": "E_vdwl",
    "ecoul": "E_coul", "epair": "E_pair", "ebond": "E_bond", "eangle": "E_angle",
    "edihed": "E_dihed", "eimp": "E_impro", "emol": "E_mol", "elong": "E_long",
    "etail": "E_tail", "tpcpu": "T/CPU", "spcpu": "S/CPU", "cpuremain": "CPULeft",
    "timeremain": "TimeoutLeft",
}

_STEP_NAMES = ("step", "timestep")


class MissingColumnError(InputError, KeyError):
    """A column asked for by name is not in the table (an :class:`InputError` and a
    :class:`KeyError`)."""


@dataclass
class ThermoRun:
    """One thermo table: a run or minimize section of a log, or a thermo file.

    Attributes
    ----------
    index
        0-based number of the section in the log (0 for a thermo file).
    columns
        Column names as in the header (a repeated name gets a ``.1``, ``.2`` suffix).
    data
        The table: float64 columns, the step column (``Step``) int64.
    first_line
        1-based line number of the header line.
    source
        The file.
    complete
        False when the section has no ``Loop time`` line (truncated log, killed engine,
        run ended by an error).
    last_line
        1-based number of the section's last line (the ``Loop time`` line if complete).
    dt
        Timestep size for the section, when known from the log (or given).
    time_reference
        ``(t0, step0)`` with time = t0 + (Step - step0)·dt, when known (see the notes of
        :mod:`jamanalysis.io.thermo.log`); ``None`` otherwise.
    style
        ``"table"`` (thermo_style one/custom), ``"yaml"``, ``"multi"``, ``"csv"`` or
        ``"text"``.
    command
        The ``run``/``minimize`` command echoed before the section, if any.
    error
        The ``ERROR`` line that ended the section, if any.
    skipped_lines
        1-based numbers of lines inside the table that were not rows of it.
    """

    index: int
    columns: list[str]
    data: pd.DataFrame
    first_line: int
    source: str
    complete: bool = True
    last_line: int | None = None
    dt: float | None = None
    time_reference: tuple[float, int] | None = None
    style: str = "table"
    command: str | None = None
    error: str | None = None
    skipped_lines: list[int] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def __contains__(self, name) -> bool:
        return self._resolve(name) is not None

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name`` as a numpy array. Besides exact header names, thermo_style
        keywords are accepted (``ke`` → ``KinEng``, ``press`` → ``Press``), and names match
        regardless of case when that is unambiguous."""
        col = self._resolve(name)
        if col is None:
            raise MissingColumnError(self.source, f"no column {name!r} in thermo table "
                                     f"{self.index} (columns: {' '.join(self.columns)})",
                                     f"line {self.first_line}")
        return self.data[col].to_numpy()

    def _resolve(self, name) -> str | None:
        if not isinstance(name, str):
            return None
        if name in self.data.columns:
            return name
        key = name.lower()
        alias = _KEYWORD_HEADERS.get(key)
        if alias is not None and alias in self.data.columns:
            return alias
        hits = [c for c in self.columns if c.lower() == key]
        if len(hits) == 1:
            return hits[0]
        if key in _STEP_NAMES:
            return self.step_column
        return None

    @property
    def step_column(self) -> str | None:
        """str | None: name of the step column (``Step``; ``TimeStep`` in fix ave/time)."""
        for c in self.columns:
            if c.lower() in _STEP_NAMES:
                return c
        return None

    @property
    def steps(self) -> np.ndarray | None:
        """(n,) int64: the step column, or None if the table has none."""
        c = self.step_column
        return None if c is None else self.data[c].to_numpy()

    @property
    def kind(self) -> str | None:
        """``"run"``, ``"minimize"``, ``"rerun"``, or None if no command was seen."""
        if not self.command:
            return None
        return self.command.split()[0]

    def time_from_steps(self) -> np.ndarray | None:
        """(n,) float: simulation time derived from the steps, or None if unknown."""
        steps = self.steps
        if steps is None or self.dt is None or self.time_reference is None:
            return None
        t0, s0 = self.time_reference
        return t0 + (steps - s0).astype(np.float64) * self.dt

    @property
    def time(self) -> np.ndarray | None:
        """(n,) float: the ``Time`` column if present, else :meth:`time_from_steps`."""
        c = self._resolve("Time")
        if c is not None:
            return self.data[c].to_numpy()
        return self.time_from_steps()

    def __repr__(self) -> str:
        state = "" if self.complete else ", incomplete"
        return (f"ThermoRun(index={self.index}, rows={len(self)}, columns={self.columns}, "
                f"source={self.source!r}, first_line={self.first_line}{state})")


def dedupe(names: list[str]) -> list[str]:
    """Column names made unique: a repeated name gets a ``.1``, ``.2`` suffix."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        if n in seen:
            seen[n] += 1
            m = f"{n}.{seen[n]}"
            while m in seen:
                seen[n] += 1
                m = f"{n}.{seen[n]}"
            seen[m] = 0
            out.append(m)
        else:
            seen[n] = 0
            out.append(n)
    return out


def table_frame(columns: list[str], arr: np.ndarray, path: str, lines: list[int]) -> pd.DataFrame:
    """DataFrame with float64 columns, the (first) step column as int64.

    Raises
    ------
    InputError
        A step value that is not an integer, or beyond a 64-bit integer (``lines`` gives
        each row's line number).
    """
    cols = {}
    for j, c in enumerate(columns):
        v = arr[:, j]
        if c.lower() in _STEP_NAMES and not any(k.lower() in _STEP_NAMES for k in columns[:j]):
            ok = np.isfinite(v) & (v == np.round(v))
            fits = np.abs(np.where(ok, v, 0.0)) < 2.0 ** 63  # a step beyond int64 would cast to garbage
            if not np.all(ok & fits):
                k = int(np.flatnonzero(~(ok & fits))[0])
                what = "is not an integer" if not ok[k] else "is beyond the range of a step (a 64-bit integer)"
                raise InputError(path, f"{c} value {float(v[k]):g} {what}", f"line {lines[k]}")
            v = v.astype(np.int64)
        cols[c] = v
    return pd.DataFrame(cols, columns=columns) if columns else pd.DataFrame()
