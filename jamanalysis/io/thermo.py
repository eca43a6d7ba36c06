"""Thermodynamic output: the thermo tables of LAMMPS log files, and thermo CSV/text files.

:func:`read_log` returns one :class:`ThermoRun` per ``run``/``minimize`` section of a LAMMPS
(or LIGGGHTS) log, plain or gzip. Supported layouts are the tabular ``thermo_style one`` /
``custom`` output (required), and also ``thermo_style yaml`` and ``multi`` (or
``thermo_modify line yaml|multi``).

How a section is found
    A section starts at the thermo header: the line after LAMMPS's ``Per MPI rank memory
    allocation`` (LIGGGHTS/old LAMMPS: ``Memory usage per processor``) line, or any line
    whose words are all names, one of them ``Step``, and which is followed by a numeric row
    of as many values. It ends at ``Loop time of ...`` (the run finished), at an ``ERROR``
    line, at the next section, or at the end of the file. Lines inside a table that are not
    rows of it (``WARNING: ...`` and its ``For more information`` line, ``fix print`` screen
    output, ...) are skipped and their numbers kept in :attr:`ThermoRun.skipped_lines`.
    A section without its ``Loop time`` line (engine killed, log truncated, run ended by an
    error) keeps the rows read so far and has ``complete=False``; its last line is dropped
    when the file does not end with a newline (it may be cut inside a number).

Simulation time
    ``ThermoRun.time`` is the ``Time`` column when the table has one. Otherwise it is
    derived from ``Step`` the way LAMMPS accumulates time, from the commands that the log
    echoes (LAMMPS writes each input command to the log unless ``echo`` is off):
    ``units`` (which sets that unit style's default timestep), ``timestep``,
    ``reset_timestep N [time T]`` (forward: the clock runs on as if the steps had been
    run; backward: it restarts at 0; ``time T`` sets it) and ``clear``. After ``read_restart`` the reference time
    is unknown, and time is ``None``; so it is when no ``units``/``timestep`` command was
    seen, or when ``fix dt/reset`` changes the timestep during a run (use a ``time``
    column then).

:func:`read_thermo_csv` reads a single table: comma-separated with a header row (``fix
print`` with a ``title``, pandas ``to_csv``), or whitespace-separated with the column names
on the last ``#`` line before the data (``fix ave/time``: ``# TimeStep c_ke ...``).
"""

from __future__ import annotations

import io
import os
import re
import zlib
from bisect import bisect_left
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import InputError

__all__ = ["ThermoRun", "read_log", "read_thermo_csv"]

#: Default timestep of each LAMMPS unit style (what the ``units`` command sets).
UNIT_TIMESTEP = {"lj": 0.005, "real": 1.0, "metal": 0.001, "si": 1.0e-8, "cgs": 1.0e-8,
                 "electron": 0.001, "micro": 2.0, "nano": 0.00045}

#: thermo_style keywords whose header name is not the keyword itself up to case.
_KEYWORD_HEADERS = {
    "pe": "PotEng", "ke": "KinEng", "etotal": "TotEng", "vol": "Volume", "evdwl": "E_vdwl",
    "ecoul": "E_coul", "epair": "E_pair", "ebond": "E_bond", "eangle": "E_angle",
    "edihed": "E_dihed", "eimp": "E_impro", "emol": "E_mol", "elong": "E_long",
    "etail": "E_tail", "tpcpu": "T/CPU", "spcpu": "S/CPU", "cpuremain": "CPULeft",
    "timeremain": "TimeoutLeft",
}

_STEP_NAMES = ("step", "timestep")
_NUM_START = frozenset(b"0123456789+-.")
_NONFINITE = (b"nan", b"inf", b"infinity")


class MissingColumnError(InputError, KeyError):
    """A column asked for by name is not in the table (an :class:`InputError` and a
    :class:`KeyError`)."""


# --------------------------------------------------------------------------------------
# ThermoRun
# --------------------------------------------------------------------------------------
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
        ``(t0, step0)`` with time = t0 + (Step - step0)·dt, when known (see the module
        notes); ``None`` otherwise.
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


# --------------------------------------------------------------------------------------
# file access
# --------------------------------------------------------------------------------------
def _read_all(path) -> tuple[bytes, bool]:
    """The file's bytes, gunzipped if gzip. Returns (data, truncated_gzip)."""
    p = os.fspath(path)
    try:
        with open(p, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise InputError(p, "no such file") from None
    except IsADirectoryError:
        raise InputError(p, "is a directory, not a file") from None
    except PermissionError:
        raise InputError(p, "cannot be read (permission denied)") from None
    except OSError as e:
        raise InputError(p, f"cannot be read ({e.strerror or e})") from None
    if raw[:2] != b"\x1f\x8b":
        return raw, False
    parts = []
    rest = raw
    while rest:
        d = zlib.decompressobj(16 + zlib.MAX_WBITS)
        try:
            parts.append(d.decompress(rest))
            if not d.eof:
                parts.append(d.flush())
                return b"".join(parts), True
        except zlib.error as e:
            raise InputError(p, f"corrupt gzip data ({e})") from None
        rest = d.unused_data
        if not rest.strip(b"\0"):
            break
        if rest[:2] != b"\x1f\x8b":
            raise InputError(p, "trailing garbage after the gzip data")
    return b"".join(parts), False


def _dedupe(names: list[str]) -> list[str]:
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


def _is_number(tok: bytes) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _row_like(tok0: bytes) -> bool:
    """Cheap test of a row's first token: starts like a number (or is nan/inf)."""
    if tok0[0] in _NUM_START:
        return True
    return tok0.lower() in _NONFINITE


def _parse_rows(rows: list[bytes], ncol: int) -> tuple[np.ndarray, list[int]]:
    """Rows of whitespace-separated numbers → (n, ncol) float64; indices of rows that did
    not parse are returned (and left out)."""
    if not rows:
        return np.empty((0, ncol)), []
    try:
        arr = pd.read_csv(io.BytesIO(b"\n".join(rows)), sep=r"\s+", header=None,
                          dtype=np.float64, engine="c").to_numpy()
        if arr.shape == (len(rows), ncol):
            return arr, []
    except (ValueError, pd.errors.ParserError):
        pass
    good, bad = [], []
    for i, r in enumerate(rows):
        try:
            vals = [float(t) for t in r.split()]
        except ValueError:
            bad.append(i)
            continue
        if len(vals) == ncol:
            good.append(vals)
        else:
            bad.append(i)
    return (np.array(good, dtype=np.float64).reshape(-1, ncol)), bad


def _frame(columns: list[str], arr: np.ndarray, path: str, lines: list[int]) -> pd.DataFrame:
    """DataFrame with float64 columns, the step column as int64."""
    cols = {}
    for j, c in enumerate(columns):
        v = arr[:, j]
        if c.lower() in _STEP_NAMES and not any(k.lower() in _STEP_NAMES for k in columns[:j]):
            ok = np.isfinite(v) & (v == np.round(v))
            if not np.all(ok):
                k = int(np.flatnonzero(~ok)[0])
                raise InputError(path, f"{c} value {float(v[k]):g} is not an integer", f"line {lines[k]}")
            v = v.astype(np.int64)
        cols[c] = v
    return pd.DataFrame(cols, columns=columns) if columns else pd.DataFrame()


# --------------------------------------------------------------------------------------
# read_log
# --------------------------------------------------------------------------------------
_ANCHOR = re.compile(
    rb"^(?:(?P<mem>Per MPI rank memory|Memory usage per processor)"
    rb"|(?P<loop>Loop time of )"
    rb"|(?P<err>ERROR)"
    rb"|[ \t]*(?P<cmd>timestep|units|reset_timestep|read_restart|clear|run|minimize|rerun)(?=[ \t\r]|$)"
    rb"|[ \t]*(?P<info>Time step[ \t]*:))[^\n]*",
    re.M,
)
_MULTI_DASH = re.compile(rb"^-+\s*Step\s+(\S+)\s+-+\s*CPU\s*=\s*(\S+)")
_PAIR = re.compile(rb"(\S+)\s*=\s*(\S+)")
_PAIR_START = re.compile(rb"^\s*[A-Za-z_][^\s=]*\s+=\s")
_SKIP_MULTI = re.compile(rb"^\s*(?:WARNING|For more information)")


@dataclass
class _Section:
    start: int          # byte offset of the header line
    body: int           # byte offset where rows may begin
    style: str          # "table" | "yaml" | "multi"
    columns: list[str] | None = None


class _Lines:
    """Byte offset → line number, for increasing offsets mostly."""

    def __init__(self, data: bytes):
        self.data = data
        self.pos = 0
        self.line = 1

    def number(self, pos: int) -> int:
        if pos < self.pos:
            self.pos, self.line = 0, 1
        self.line += self.data.count(b"\n", self.pos, pos)
        self.pos = pos
        return self.line


def _line_bounds(data: bytes, pos: int) -> tuple[int, int]:
    s = data.rfind(b"\n", 0, pos) + 1
    e = data.find(b"\n", pos)
    return s, (len(data) if e < 0 else e)


def _next_line(data: bytes, pos: int, stop: int, skip_warnings: bool) -> tuple[int, int] | None:
    """(start, end) of the first non-blank line at or after pos (optionally skipping
    WARNING lines), before stop."""
    while pos < stop:
        e = data.find(b"\n", pos)
        e = len(data) if e < 0 else e
        ln = data[pos:e]
        if ln.strip() and not (skip_warnings and _SKIP_MULTI.match(ln)):
            return pos, e
        pos = e + 1
    return None


def _table_header(data: bytes, s: int, e: int, stop: int) -> list[str] | None:
    """Column names if the line at [s, e) is a table header followed by a matching row (or
    by nothing but warnings up to the end of the file)."""
    if e == len(data) and not data.endswith(b"\n"):
        return None  # the last line of a cut file may be cut itself
    toks = data[s:e].split()
    if not toks or toks[0].startswith((b"#", b"WARNING", b"ERROR")) or b"=" in toks:
        return None
    if any(_is_number(t) for t in toks):
        return None
    nxt = e + 1
    while True:
        ln = _next_line(data, nxt, stop, skip_warnings=False)
        if ln is None or (ln[1] == len(data) and not data.endswith(b"\n")):
            ok = stop >= len(data)  # nothing (or only a possibly cut line) follows
            break
        row = data[ln[0]:ln[1]].split()
        if row[0][:1].isalpha() and not row[0].lower() in _NONFINITE:
            if _SKIP_MULTI.match(data[ln[0]:ln[1]]):
                nxt = ln[1] + 1
                continue
            ok = False
            break
        ok = len(row) == len(toks) and all(_is_number(t) for t in row)
        break
    if not ok:
        return None
    return _dedupe([t.decode("utf-8", "replace") for t in toks])


def _find_sections(data: bytes, mems: list[int]) -> list[_Section]:
    found: dict[int, _Section] = {}
    n = len(data)
    for m in mems:
        _, e = _line_bounds(data, m)
        ln = _next_line(data, e + 1, n, skip_warnings=False)
        if ln is None:
            continue
        s, le = ln
        text = data[s:le]
        if text.strip() == b"---":
            found[s] = _Section(s, s, "yaml")
        elif _MULTI_DASH.match(text) or _PAIR_START.match(text):
            found[s] = _Section(s, s, "multi")
        else:
            cols = _table_header(data, s, le, n)
            if cols is not None:
                found[s] = _Section(s, le + 1, "table", cols)
    # headers without a memory line before them (hand-made or unusual logs)
    k = data.find(b"Step")
    while k >= 0:
        if (k == 0 or data[k - 1] in b" \t\n") and (k + 4 == n or data[k + 4] in b" \t\r\n"):
            s, e = _line_bounds(data, k)
            if s not in found:
                cols = _table_header(data, s, e, n)
                if cols is not None and "Step" in cols:
                    found[s] = _Section(s, e + 1, "table", cols)
            k = data.find(b"Step", e)
        else:
            k = data.find(b"Step", k + 4)
    return [found[s] for s in sorted(found)]


def _table_rows(data: bytes, body: int, end: int, ncol: int, cut_last: bool):
    """Candidate rows of a table in data[body:end] → (rows, row_line_offsets, skipped_offsets)
    where offsets are line indices relative to the body's first line."""
    lines = data[body:end].split(b"\n")
    if cut_last and lines:
        lines[-1] = b""  # possibly cut inside a number
    rows, where, skipped = [], [], []
    for i, ln in enumerate(lines):
        t = ln.split()
        if not t:
            continue
        if len(t) == ncol and _row_like(t[0]):
            rows.append(ln)
            where.append(i)
        else:
            skipped.append(i)
    return rows, where, skipped


def _yaml_section(data, sec, end, cut_last, path, lines):
    block = data[sec.body:end].split(b"\n")
    if cut_last and block:
        block[-1] = b""
    cols = None
    rows, where, skipped = [], [], []
    for i, ln in enumerate(block):
        st = ln.strip()
        if not st or st in (b"---", b"...", b"data:"):
            continue
        if st.startswith(b"keywords:") and cols is None:
            inner = st[len(b"keywords:"):].strip().lstrip(b"[").rstrip(b"]")
            cols = [t.strip().strip(b"'\"").decode("utf-8", "replace")
                    for t in inner.split(b",") if t.strip()]
            continue
        if st.startswith(b"- [") and st.endswith(b"]"):
            rows.append(st[3:-1].replace(b",", b" "))
            where.append(i)
        else:
            skipped.append(i)
    if cols is None:
        raise InputError(path, "YAML thermo block has no 'keywords:' line",
                         f"line {lines.number(sec.start)}")
    return _dedupe(cols), rows, where, skipped


def _multi_section(data, sec, end, cut_last, path):
    block = data[sec.body:end].split(b"\n")
    if cut_last and block:
        block[-1] = b""
    records: list[dict[str, float]] = []
    starts: list[int] = []
    cur: dict[str, float] | None = None
    from_dash = False
    skipped = []
    for i, ln in enumerate(block):
        if not ln.strip():
            continue
        if _SKIP_MULTI.match(ln):
            skipped.append(i)
            continue
        m = _MULTI_DASH.match(ln)
        pairs = []
        if m:
            cur = {}
            from_dash = True
            records.append(cur)
            starts.append(i)
            pairs = [(b"Step", m.group(1)), (b"CPU", m.group(2))]
        else:
            pairs = _PAIR.findall(ln)
            if not pairs:
                skipped.append(i)
                continue
        try:
            vals = [(k.decode("utf-8", "replace"), float(v)) for k, v in pairs]
        except ValueError:
            skipped.append(i)
            continue
        for k, v in vals:
            if m is None and from_dash and k in ("Step", "CPU") and cur.get(k) == v:
                continue  # custom style with line multi repeats Step below the dash line
            if cur is None or k in cur:
                from_dash = False
                cur = {}
                records.append(cur)
                starts.append(i)
            cur[k] = v
    cols: list[str] = []
    for r in records:
        for k in r:
            if k not in cols:
                cols.append(k)
    if records and len(records[-1]) < len(cols) and cut_last:
        records.pop()
        starts.pop()
    arr = np.array([[r.get(c, np.nan) for c in cols] for r in records],
                   dtype=np.float64).reshape(len(records), len(cols))
    return cols, arr, starts, skipped


def read_log(path: str | os.PathLike) -> list[ThermoRun]:
    """All thermo tables of a LAMMPS log (plain or gzip), one :class:`ThermoRun` per
    run/minimize section, in file order. See the module notes for what is recognised.

    Raises
    ------
    InputError
        The file cannot be read, is empty, or has no thermo table.
    """
    p = os.fspath(path)
    data, _truncated = _read_all(p)  # a cut gzip stream reads like a cut log
    if not data.strip():
        raise InputError(p, "file is empty")
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n")
    n = len(data)

    mems, loops, errs, events = [], [], [], []
    for m in _ANCHOR.finditer(data):
        kind = m.lastgroup
        if kind == "mem":
            mems.append(m.start())
        elif kind == "loop":
            loops.append(m.start())
        elif kind == "err":
            errs.append(m.start())
        else:
            events.append((m.start(), kind, m.group(0)))
    sections = _find_sections(data, mems)
    if not sections:
        raise InputError(p, "no thermo table found (is this a LAMMPS log?)")

    lines = _Lines(data)
    starts = [s.start for s in sections]
    # what precedes a section's header belongs to it: its memory line, warnings, command
    boundaries = starts[1:] + [n]
    runs: list[ThermoRun] = []

    # LAMMPS time bookkeeping: time = atime + (step - atimestep) * dt
    dt: float | None = None
    atime: float | None = 0.0
    atimestep: int | None = 0
    cur_step: int | None = 0
    ev = 0
    for idx, sec in enumerate(sections):
        command = None
        while ev < len(events) and events[ev][0] < sec.start:
            _, kind, text = events[ev]
            ev += 1
            toks = text.split()
            if kind == "info":
                try:
                    dt = float(text.split(b":", 1)[1].split()[0])
                except (ValueError, IndexError):
                    pass
                continue
            name = toks[0].decode()
            arg = toks[1] if len(toks) > 1 else b""
            if name in ("run", "minimize", "rerun"):
                command = text.decode("utf-8", "replace").strip()
            elif name in ("timestep", "units"):
                new = UNIT_TIMESTEP.get(arg.decode("utf-8", "replace")) if name == "units" else None
                if name == "timestep":
                    try:
                        new = float(arg)
                    except ValueError:
                        new = None  # unsubstituted variable; LAMMPS echoes the expanded line too
                if new is None:
                    continue
                if atime is not None and cur_step is not None:
                    if dt is not None:
                        atime += (cur_step - atimestep) * dt
                    elif cur_step != atimestep:
                        atime = None  # time advanced under an unknown timestep
                    atimestep = cur_step
                dt = new
            elif name == "reset_timestep":
                try:
                    new_step = int(arg)
                except ValueError:
                    continue
                if len(toks) >= 4 and toks[2] == b"time":
                    try:
                        atime, atimestep = float(toks[3]), new_step
                    except ValueError:
                        atime = None
                elif cur_step is None:
                    atime = None
                elif new_step < cur_step:
                    atime, atimestep = 0.0, new_step  # LAMMPS restarts the clock
                # forward: LAMMPS advances the clock as if the steps had been run
                cur_step = new_step
            elif name == "read_restart":
                dt = atime = atimestep = cur_step = None
            elif name == "clear":
                dt, atime, atimestep, cur_step = UNIT_TIMESTEP["lj"], 0.0, 0, 0

        limit = boundaries[idx]
        i = bisect_left(loops, sec.body)
        loop = loops[i] if i < len(loops) and loops[i] < limit else None
        j = bisect_left(errs, sec.body)
        err = errs[j] if j < len(errs) and errs[j] < limit else None
        end = min(x for x in (loop, err, limit) if x is not None)
        complete = loop is not None and end == loop
        error = None
        if err is not None and end == err:
            error = data[err:_line_bounds(data, err)[1]].decode("utf-8", "replace").strip()
        cut_last = not complete and end == n and not data.endswith(b"\n")

        first_line = lines.number(sec.start)
        body_line = lines.number(sec.body) if sec.body <= n else first_line + 1
        if sec.style == "multi":
            cols, arr, where, skipped = _multi_section(data, sec, end, cut_last, p)
            bad = []
        else:
            if sec.style == "yaml":
                cols, rows, where, skipped = _yaml_section(data, sec, end, cut_last, p, lines)
            else:
                cols = sec.columns
                rows, where, skipped = _table_rows(data, sec.body, end, len(cols), cut_last)
            arr, bad = _parse_rows(rows, len(cols))
            if bad:
                skipped = sorted(skipped + [where[b] for b in bad])
                bs = set(bad)
                where = [w for k, w in enumerate(where) if k not in bs]
        row_lines = [body_line + w for w in where]
        df = _frame(cols, arr, p, row_lines)
        if complete:
            last_line = lines.number(loop)
        else:
            last_line = lines.number(end) - (1 if end < n or data.endswith(b"\n") else 0)
        run = ThermoRun(index=idx, columns=list(cols), data=df, first_line=first_line, source=p,
                        complete=complete, last_line=max(last_line, first_line), dt=dt,
                        style=sec.style, command=command, error=error,
                        skipped_lines=[body_line + s for s in skipped])
        if dt is not None and atime is not None and atimestep is not None:
            run.time_reference = (float(atime), int(atimestep))
        steps = run.steps
        if steps is not None and len(steps):
            cur_step = int(steps[-1])
        runs.append(run)
    return runs


# --------------------------------------------------------------------------------------
# read_thermo_csv
# --------------------------------------------------------------------------------------
def _split(line: str, delim: str | None) -> list[str]:
    if delim is None:
        return line.split()
    return [f.strip().strip('"').strip("'").strip() for f in line.split(delim)]


def _all_numbers(fields: list[str]) -> bool:
    if not fields:
        return False
    try:
        for f in fields:
            float(f)
    except ValueError:
        return False
    return True


def read_thermo_csv(path: str | os.PathLike, *, dt: float | None = None) -> ThermoRun:
    """One thermo table from a CSV file (header row of names) or a whitespace-separated text
    file whose names are on the last ``#`` line before the data (``fix ave/time``).
    Plain or gzip. ``dt``, if given, lets :attr:`ThermoRun.time` be derived from the step
    column (time = Step·dt).

    Raises
    ------
    InputError
        Empty file, no header, no numeric rows, rows of unequal length, a non-numeric,
        empty, NaN or infinite value, or a non-integer step.
    """
    p = os.fspath(path)
    raw, truncated = _read_all(p)
    if truncated:
        raise InputError(p, "gzip data is truncated")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(p, f"not a text file (invalid UTF-8 at byte {e.start})") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    if not text.strip():
        raise InputError(p, "file is empty")
    all_lines = text.split("\n")

    comments: list[str] = []
    header: list[str] | None = None
    header_line = 0
    delim: str | None = None
    data_start = None
    for i, raw_line in enumerate(all_lines):
        line = raw_line.rstrip("\r")
        st = line.strip()
        if not st:
            continue
        if st.startswith("#"):
            comments.append((i, st.lstrip("#").strip()))
            continue
        delim = "," if "," in st else None
        fields = _split(st, delim)
        if _all_numbers(fields):
            if not comments:
                raise InputError(p, "no header row with column names before the data",
                                 f"line {i + 1}")
            header_line, htext = comments[-1]
            hdelim = "," if "," in htext else None
            header = _split(htext, hdelim)
            data_start = i
        else:
            header, header_line = fields, i
            data_start = i + 1
        break
    if header is None:
        raise InputError(p, "no data rows (only comments)")
    style = "csv" if delim == "," else "text"
    drop_index = bool(header) and header[0] == "" and len(header) > 1
    if any(h == "" for h in header[1 if drop_index else 0:]):
        raise InputError(p, "empty column name in the header", f"line {header_line + 1}")
    ncol = len(header)

    rows: list[str] = []
    linenos: list[int] = []
    for i in range(data_start, len(all_lines)):
        line = all_lines[i].rstrip("\r")
        st = line.strip()
        if not st or st.startswith("#"):
            continue
        k = st.count(",") + 1 if delim == "," else len(st.split())
        if k != ncol:
            raise InputError(p, f"row has {k} values but the header names {ncol} columns",
                             f"line {i + 1}")
        rows.append(st)
        linenos.append(i + 1)
    if not rows:
        raise InputError(p, "no numeric data rows", f"after line {header_line + 1}")

    sep = "," if delim == "," else r"\s+"
    try:
        arr = pd.read_csv(io.StringIO("\n".join(rows)), sep=sep, header=None,
                          dtype=np.float64, engine="c", skipinitialspace=True).to_numpy()
        if arr.shape != (len(rows), ncol):
            raise ValueError("shape")
    except (ValueError, pd.errors.ParserError):
        for r, ln in zip(rows, linenos):
            for j, f in enumerate(_split(r, delim)):
                try:
                    float(f)
                except ValueError:
                    raise InputError(p, f"non-numeric value {f[:30]!r} in column "
                                     f"{header[j] or j + 1!r}", f"line {ln}") from None
        raise InputError(p, "rows could not be parsed as numbers",
                         f"lines {linenos[0]}-{linenos[-1]}") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        r, j = (int(x[0]) for x in np.nonzero(bad))
        raise InputError(p, f"empty, NaN or infinite value in column {header[j] or j + 1!r}",
                         f"line {linenos[r]}")
    if drop_index:
        header, arr = header[1:], arr[:, 1:]
    cols = _dedupe(header)
    df = _frame(cols, arr, p, linenos)
    run = ThermoRun(index=0, columns=cols, data=df, first_line=header_line + 1, source=p,
                    complete=True, last_line=linenos[-1], dt=dt, style=style)
    if dt is not None:
        run.time_reference = (0.0, 0)
    return run
