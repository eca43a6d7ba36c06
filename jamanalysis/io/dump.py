"""LAMMPS dump readers: per-atom (``dump custom``/``atom``) and local (``dump local``) files.

Both stream frame by frame (plain text or gzip) and parse each frame's block of lines into
float64 arrays, only the columns an analysis needs. Any column order is accepted;
coordinates may be wrapped (``x``), unwrapped (``xu``), scaled (``xs``) or
scaled-unwrapped (``xsu``), with optional image flags; boxes may be orthogonal, restricted
triclinic (``xy xz yz``) or general triclinic (``abc origin``); boundary flags (``pp``,
``fm``, ...) are kept.

Data lines are parsed by :mod:`jamanalysis.io._columns` (pyarrow's CSV reader, pandas for
text it refuses); the digits the numbers were written with are read by
:mod:`jamanalysis.io.precision`.
"""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np

from ..box import Box
from ..errors import InputError
from ..frame import Frame
from ._columns import _check_finite, _parse_block
from ._lines import LineSource
from .precision import DumpPrecision, _frame_precision, _value_error, _written_digits

__all__ = ["DumpReader", "LocalDumpReader", "LocalFrame", "read_frame", "CONTACT_ROLES",
           "DEFAULT_CONTACT_LAYOUT", "LIGGGHTS_CONTACT_LAYOUT", "FrameSelector", "DumpPrecision"]

FrameSelector = "str | int"

#: Roles a local contact dump column can play.
CONTACT_ROLES = ("id1", "id2", "dist", "fn", "ftx", "fty", "ftz", "ftmag", "fnx", "fny", "fnz", "overlap")
#: Default layout: ``compute property/local patom1 patom2`` then
#: ``compute pair/local dist force p1 p2 p3 p4`` (gran/hooke/history: p1-p3 tangential
#: force on atom 1, p4 its magnitude; ``force`` is the signed normal force).
DEFAULT_CONTACT_LAYOUT = ("id1", "id2", "dist", "fn", "ftx", "fty", "ftz", "ftmag")
#: LIGGGHTS layout (``columns="liggghts"``): ``compute pair/gran/local id force_normal
#: force_tangential delta`` dumped in order: the two ids and the periodicity flag, the
#: normal force on atom 1 (a vector: ``fnx fny fnz``; the signed magnitude is its
#: projection on r_1 − r_2), the tangential force on atom 1, the overlap.
LIGGGHTS_CONTACT_LAYOUT = ("id1", "id2", None, "fnx", "fny", "fnz", "ftx", "fty", "ftz", "overlap")

_INT_COLUMNS = {"id", "type", "ix", "iy", "iz", "mol", "proc"}
_POSITION_SETS = (("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs"), ("xsu", "ysu", "zsu"))


@dataclass
class _Header:
    timestep: int
    n: int
    box: Box
    columns: list[str]
    line: int  # line number of the first data line
    time: float | None = None
    offset: int = 0  # text offset of the frame's first header line
    start_lineno: int = 0  # lines before the frame
    consumed: bool = False
    to_eof: bool = False  # the frame is known to run to the end of the file
    text: object = None  # the frame's data lines, when already read
    box_digits: int = 17  # significant digits of the box bounds as written
    cell_error: np.ndarray = field(default_factory=lambda: np.zeros(3))  # bound per cell vector


def _bad(path, msg, line):
    return InputError(path, msg, f"line {line}")


def _read_header(src: LineSource, data_item: str) -> _Header | None:
    """Read one frame header up to and including ``ITEM: <data_item> ...``; None at EOF."""
    path = src.path
    line = src.readline()
    while line is not None and not line.strip():
        line = src.readline()
    if line is None:
        return None
    text = line.decode("utf-8", "replace").strip()
    if text != "ITEM: TIMESTEP":
        raise _bad(path, f"expected 'ITEM: TIMESTEP', found {text[:40]!r}", src.lineno)
    timestep = None
    n = None
    box = None
    time = None
    count_item = "NUMBER OF ATOMS" if data_item == "ATOMS" else "NUMBER OF ENTRIES"

    def value_line(what):
        v = src.readline()
        if v is None:
            raise _bad(path, f"file ends inside the frame header (expected {what})", src.lineno)
        return v.decode("utf-8", "replace").strip()

    pending = "TIMESTEP"
    while True:
        if pending == "TIMESTEP":
            v = value_line("the timestep")
            try:
                timestep = int(v.split()[0])
            except (ValueError, IndexError):
                raise _bad(path, f"timestep is not an integer: {v[:40]!r}", src.lineno) from None
        raw = src.readline()
        if raw is None:
            raise _bad(path, f"file ends inside the frame header (no 'ITEM: {data_item}' line)", src.lineno)
        item = raw.decode("utf-8", "replace").strip()
        if not item.startswith("ITEM:"):
            raise _bad(path, f"expected an 'ITEM:' line, found {item[:40]!r}", src.lineno)
        key = item[5:].strip()
        pending = ""
        if key == "UNITS":
            value_line("the units")
        elif key == "TIME":
            v = value_line("the time")
            try:
                time = float(v)
            except ValueError:
                raise _bad(path, f"time is not a number: {v[:40]!r}", src.lineno) from None
        elif key == count_item:
            v = value_line("the count")
            try:
                n = int(v)
            except ValueError:
                raise _bad(path, f"count is not an integer: {v[:40]!r}", src.lineno) from None
            if n < 0:
                raise _bad(path, f"negative count {n}", src.lineno)
        elif key.startswith("BOX BOUNDS"):
            box, box_digits, cell_error = _read_bounds(src, key[len("BOX BOUNDS"):].split())
        elif key.startswith(data_item) and (len(key) == len(data_item) or key[len(data_item)] == " "):
            columns = key[len(data_item):].split()
            break
        elif key.startswith("ATOMS") or key.startswith("ENTRIES") or key.startswith("NUMBER OF"):
            kind = "atom" if data_item == "ATOMS" else "local"
            raise _bad(path, f"this is not a {kind} dump ('ITEM: {key[:30]}')", src.lineno)
        else:
            raise _bad(path, f"unknown header item 'ITEM: {key[:30]}'", src.lineno)
    if n is None:
        raise _bad(path, f"frame header has no 'ITEM: {count_item}'", src.lineno)
    if box is None:
        raise _bad(path, "frame header has no 'ITEM: BOX BOUNDS'", src.lineno)
    if not columns:
        raise _bad(path, f"'ITEM: {data_item}' line names no columns", src.lineno)
    return _Header(timestep, n, box, _dedupe(columns), src.lineno + 1, time,
                   box_digits=box_digits, cell_error=cell_error)


def _dedupe(columns: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for c in columns:
        if c in seen:
            seen[c] += 1
            out.append(f"{c}.{seen[c]}")
        else:
            seen[c] = 0
            out.append(c)
    return out


def _read_bounds(src: LineSource, words: list[str]) -> tuple[Box, int, np.ndarray]:
    """The box, the significant digits its bounds were written with and a bound on the
    error of each cell vector that this rounding makes."""
    path = src.path
    general = len(words) >= 2 and words[0] == "abc" and words[1] == "origin"
    tilted = len(words) >= 3 and words[:3] == ["xy", "xz", "yz"]
    flags = words[2:] if general else words[3:] if tilted else words
    if not flags:
        flags = ["pp", "pp", "pp"]  # very old dumps carry no flags: LAMMPS's default
    if len(flags) != 3 or any(len(f) != 2 or set(f) - set("pfsm") for f in flags):
        raise _bad(path, f"bad boundary flags {' '.join(flags)!r}", src.lineno)
    rows = []
    tokens = []
    for _ in range(3):
        raw = src.readline()
        if raw is None:
            raise _bad(path, "file ends inside the box bounds", src.lineno)
        try:
            rows.append([float(v) for v in raw.split()])
        except ValueError:
            raise _bad(path, f"box bounds are not numbers: {raw[:40].decode('utf-8', 'replace')!r}", src.lineno) from None
        want = 4 if general else 3 if tilted else 2
        tokens.extend(raw.split()[:want])
        if len(rows[-1]) < want:
            raise _bad(path, f"box bounds line needs {want} numbers", src.lineno)
        if not np.all(np.isfinite(rows[-1][:want])):
            raise _bad(path, "box bounds are not finite", src.lineno)
    b = np.array([r[:4 if general else 3 if tilted else 2] for r in rows])
    # LAMMPS writes the bounds with %-1.16e (17 digits), LIGGGHTS with %g (6); a shorter
    # token is a %g one whose trailing zeros were dropped ("10" for 10.0000)
    digits = max(_written_digits(tokens)[0] or 0, 6)
    e = _value_error(b, digits, None)
    if general:
        h = b[:, :3].T  # rows are a, b, c → columns
        return Box(h=h, origin=b[:, 3], boundary=tuple(flags)), digits, e[:, :3].sum(axis=1)
    if tilted:
        # the cell's edges are bounds minus tilts: each vector's error is bounded by the
        # errors of the numbers it is made of (twice for tilts, which enter twice)
        exy, exz, eyz = e[0, 2], e[1, 2], e[2, 2]
        ex = e[0, 0] + e[0, 1] + 2 * (exy + exz)
        ey = e[1, 0] + e[1, 1] + 2 * eyz
        ez = e[2, 0] + e[2, 1]
        err = np.array([ex, exy + ey, exz + eyz + ez])
        return Box.from_lammps_bounding(b[:, :2], tilt=b[:, 2], boundary=tuple(flags)), digits, err
    return Box.from_lammps_bounding(b, boundary=tuple(flags)), digits, e[:, 0] + e[:, 1]


# --------------------------------------------------------------------------- parsing


def _frame_text(src: LineSource, header: _Header, where: str):
    """The frame's data lines as one buffer (a view of the map for a plain file)."""
    path = src.path
    header.consumed = True
    if header.text is not None:
        text, header.text = header.text, None
        return text
    if header.to_eof:
        return src.take_rest()
    data, got = src.take(header.n)
    if got != header.n:
        raise InputError(path, f"file ends inside a frame: expected {header.n} data lines, found {got}", where)
    return data


class _FrameFile:
    """Shared frame iteration/selection over one dump file."""

    data_item = "ATOMS"

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)

    def _headers(self, src: LineSource) -> Iterator[tuple[int, _Header]]:
        """Yield (index, header) with ``src`` at the frame's data; data the consumer did not
        parse is skipped when the iteration resumes."""
        k = -1
        while True:
            offset, lineno = src.tell(), src.lineno
            header = _read_header(src, self.data_item)
            if header is None:
                break
            k += 1
            header.offset, header.start_lineno = offset, lineno
            yield k, header
            if not header.consumed:
                got = src.skip(header.n)
                if got != header.n:
                    raise InputError(self.path, f"file ends inside a frame: expected {header.n} data lines, "
                                     f"found {got}", f"frame {k}, timestep {header.timestep}")
            src.release()
        if k < 0:
            raise InputError(self.path, "file is empty (no frames)")

    def _select(self, select) -> Iterator[tuple[int, _Header, LineSource]]:
        """Yield (index, header, source) of the selected frames, ``source`` positioned at
        the frame's data lines (parse them before advancing)."""
        with LineSource(self.path) as src:
            if (select == "last" or (isinstance(select, int) and select < 0)) and not src.mapped:
                # gzip: going back means decompressing from the start again; one pass that
                # keeps the text of the last |select| frames instead
                want = -1 if select == "last" else select
                kept: deque = deque(maxlen=-want)
                for k, h in self._headers(src):
                    h.text = _frame_text(src, h, f"frame {k}, timestep {h.timestep}, from line {h.line}")
                    kept.append((k, h))
                if -want > len(kept):
                    raise InputError(self.path, f"frame {select} requested but the file has {len(kept)} frames")
                k, header = kept[0]
                header.consumed = False
                yield k, header, src
                return
            if select == "last" or (isinstance(select, int) and select < 0):
                # first pass: find the frames (headers only), then go back to the one wanted
                marks = [(k, h.offset, h.start_lineno) for k, h in self._headers(src)]
                want = -1 if select == "last" else select
                if -want > len(marks):
                    raise InputError(self.path, f"frame {select} requested but the file has {len(marks)} frames")
                k, offset, lineno = marks[want]
                src.seek(offset, lineno)
                header = _read_header(src, self.data_item)
                header.to_eof = k == marks[-1][0]  # checked by the first pass: nothing follows
                yield k, header, src
                return
            for k, header in self._headers(src):
                if select == "all" or (isinstance(select, set) and header.timestep in select) or select == k:
                    yield k, header, src
                    if isinstance(select, int):
                        return
            if isinstance(select, int):
                raise InputError(self.path, f"frame {select} requested but the file has {k + 1} frames")

    def __iter__(self):
        return self.frames("all")

    def frames(self, select="all"):
        """Iterate over frames: ``"all"``, ``"last"``, an index (negative from the end), or
        a set of timesteps. Frames are parsed one at a time, as the iteration reaches them."""
        select = _check_select(select)
        for k, header, src in self._select(select):
            yield self._to_frame(k, header, src)

    def read(self, select="last"):
        """One frame (default: the last)."""
        gen = self.frames(select)
        try:
            return next(gen)
        except StopIteration:
            raise InputError(self.path, f"no frame matches {select!r}") from None
        finally:
            gen.close()

    def _to_frame(self, k: int, header: _Header, src: LineSource):
        raise NotImplementedError

    def timesteps(self) -> list[int]:
        """Timesteps of all frames (a fast scan that parses headers only)."""
        with LineSource(self.path) as src:
            return [h.timestep for _, h in self._headers(src)]


def _check_select(select):
    if select in ("all", "last") or isinstance(select, (int, set)) and not isinstance(select, bool):
        return select
    raise InputError(None, f"frame selector must be 'all', 'last', an integer or a set of timesteps, not {select!r}")


#: Optional per-atom fields a :class:`DumpReader` can read, with their columns.
OPTIONAL_FIELDS = {"type": ("type",), "mass": ("mass",), "v": ("vx", "vy", "vz"),
                   "omega": ("omegax", "omegay", "omegaz"), "img": ("ix", "iy", "iz")}


class DumpReader(_FrameFile):
    """Reader of LAMMPS/LIGGGHTS per-atom dump files (plain or gzip).

    Parameters
    ----------
    path
        The dump file.
    radius
        Radius to use when the dump has neither a ``radius`` nor a ``diameter`` column.
    extra
        Further per-atom columns to keep in :attr:`Frame.extra` (e.g. ``["c_contact"]``).
    fields
        The optional per-atom fields to read when the dump has them, names of
        :data:`OPTIONAL_FIELDS` (``type``, ``mass``, ``v``, ``omega``, ``img``); default all.
        Columns not asked for are not parsed as numbers (only checked to be there, not
        empty, in every row).
    allow_empty
        Whether a frame with no atoms (LAMMPS writes one before a pour has inserted any) is
        read as a frame of 0 particles; by default it is an :class:`InputError`.

    Examples
    --------
    >>> for frame in DumpReader("atoms.dump.gz"):          # doctest: +SKIP
    ...     print(frame.timestep, frame.n, frame.box.volume)
    """

    data_item = "ATOMS"

    def __init__(self, path, radius: float | None = None, extra: Sequence[str] = (), *,
                 fields: Sequence[str] | None = None, allow_empty: bool = False):
        super().__init__(path)
        self.radius = radius
        self.extra = tuple(extra)
        bad = [f for f in (fields or ()) if f not in OPTIONAL_FIELDS]
        if bad:
            raise ValueError(f"unknown per-atom field {bad[0]!r} (known: {', '.join(OPTIONAL_FIELDS)})")
        self.fields = tuple(OPTIONAL_FIELDS) if fields is None else tuple(fields)
        self.allow_empty = bool(allow_empty)

    def frames_and_precision(self, select="all") -> Iterator[tuple[Frame, DumpPrecision]]:
        """Like :meth:`frames`, each frame with the :class:`DumpPrecision` of its text."""
        select = _check_select(select)
        for k, header, src in self._select(select):
            yield self._read(k, header, src)

    def _to_frame(self, k: int, header: _Header, src: LineSource) -> Frame:
        return self._read(k, header, src)[0]

    def _read(self, k: int, header: _Header, src: LineSource | None, data=None) -> tuple[Frame, DumpPrecision]:
        """The frame whose header is ``header``: its lines read from ``src``, or ``data``."""
        path = self.path
        where = f"frame {k}, timestep {header.timestep}, from line {header.line}"
        cols = set(header.columns)
        if "id" not in cols:
            raise InputError(path, "missing required column 'id'", where)
        pos_set = next((s for s in _POSITION_SETS if set(s) <= cols), None)
        if pos_set is None:
            raise InputError(path, "missing coordinate columns (need x y z, xu yu zu, xs ys zs or xsu ysu zsu)", where)
        rad_col = "radius" if "radius" in cols else "diameter" if "diameter" in cols else None
        if rad_col is None and self.radius is None:
            raise InputError(path, "missing required column 'radius' (or 'diameter')", where)
        use = ["id", *pos_set]
        if rad_col:
            use.append(rad_col)
        have = {f: list(OPTIONAL_FIELDS[f]) for f in self.fields if set(OPTIONAL_FIELDS[f]) <= cols}
        for v in have.values():
            use.extend(v)
        missing_extra = [c for c in self.extra if c not in cols]
        if missing_extra:
            raise InputError(path, f"missing requested column '{missing_extra[0]}'", where)
        use.extend(c for c in self.extra if c not in use)
        scaled = pos_set[0].startswith("xs")
        box = header.box
        if header.n == 0:
            if not self.allow_empty:
                raise InputError(path, "frame has no atoms", where)
            return self._empty(header, path, where, have), DumpPrecision(
                None, None, header.box_digits, header.cell_error, scaled, rad_col)
        if data is None:
            data = _frame_text(src, header, where)
        precision = _frame_precision(data, header, pos_set, scaled, rad_col)
        df = _parse_block(path, header, use, _INT_COLUMNS, where, data)
        del data
        _check_finite(path, df, use, where)
        xyz = np.column_stack([df[c] for c in pos_set])
        if scaled:
            xyz = box.to_cartesian(xyz)
        images = np.column_stack([df[c] for c in have["img"]]) if "img" in have else None
        if pos_set[0] in ("xu", "xsu"):
            images = None  # already unwrapped
        if rad_col == "radius":
            radii = df["radius"]
        elif rad_col == "diameter":
            radii = 0.5 * df["diameter"]
        else:
            radii = np.full(header.n, float(self.radius))
        frame = Frame(
            timestep=header.timestep,
            box=box,
            ids=df["id"],
            positions=np.ascontiguousarray(xyz),
            radii=radii,
            masses=df["mass"] if "mass" in have else None,
            velocities=np.column_stack([df[c] for c in have["v"]]) if "v" in have else None,
            omegas=np.column_stack([df[c] for c in have["omega"]]) if "omega" in have else None,
            types=df["type"] if "type" in have else None,
            images=images,
            source=path,
            extra={c: df[c] for c in self.extra},
        )
        try:
            return frame.validate(), precision
        except InputError as e:
            raise InputError(path, e.message, where) from None

    def _empty(self, header: _Header, path, where, have) -> Frame:
        """A frame of no atoms (the cell checked)."""
        box = header.box
        if box.volume <= 0 or not np.isfinite(box.volume):
            raise InputError(path, f"cell volume is {box.volume:g}; it must be positive", where)
        header.consumed = True
        z1, z3 = np.zeros(0), np.zeros((0, 3))
        zi = np.zeros(0, dtype=np.int64)
        return Frame(timestep=header.timestep, box=box, ids=zi, positions=z3, radii=z1.copy(),
                     masses=z1.copy() if "mass" in have else None, velocities=z3.copy() if "v" in have else None,
                     omegas=z3.copy() if "omega" in have else None, types=zi.copy() if "type" in have else None,
                     images=np.zeros((0, 3), dtype=np.int64) if "img" in have else None, source=path,
                     extra={c: z1.copy() for c in self.extra})


@dataclass
class LocalFrame:
    """One frame of a local contact dump: one row per listed pair.

    ``fn`` is the signed normal force (repulsive positive), ``ft`` the tangential force on
    particle ``id1``; either is ``None`` when the dump lacks it.
    """

    timestep: int
    box: Box
    id1: np.ndarray
    id2: np.ndarray
    dist: np.ndarray | None
    fn: np.ndarray | None
    ft: np.ndarray | None
    source: str | None = None
    where: str | None = None
    #: normal force on ``id1`` as a vector (LIGGGHTS), when the dump has no signed ``fn``
    fn_vec: np.ndarray | None = None
    #: overlap R_1 + R_2 − |r_12| (LIGGGHTS ``delta``), when the dump has it
    overlap: np.ndarray | None = None

    @property
    def n(self) -> int:
        """int: number of rows."""
        return int(self.id1.shape[0])


class LocalDumpReader(_FrameFile):
    """Reader of LAMMPS ``dump local`` contact files.

    Parameters
    ----------
    path
        The local dump.
    columns
        Mapping of roles (:data:`CONTACT_ROLES`: ``id1 id2 dist fn ftx fty ftz ftmag``, and
        ``fnx fny fnz overlap`` for dumps that give the normal force as a vector and the
        overlap, as LIGGGHTS does) to column names of the dump's ``ITEM: ENTRIES`` line.
        Roles not given take the default layout by position (``patom1 patom2`` then
        ``pair/local dist force p1 p2 p3 p4``) when the dump has those columns. The string
        ``"liggghts"`` takes :data:`LIGGGHTS_CONTACT_LAYOUT` by position instead.
        ``id1``/``id2`` are required; forces are optional.
    """

    data_item = "ENTRIES"

    def __init__(self, path, columns: dict[str, str] | str | None = None):
        super().__init__(path)
        self.layout = "lammps"
        if isinstance(columns, str):
            if columns.strip().lower() != "liggghts":
                raise InputError(None, f"unknown contact layout '{columns}' (known: liggghts, or ROLE=COLUMN pairs)")
            self.layout = "liggghts"
            columns = None
        columns = dict(columns or {})
        bad = [r for r in columns if r not in CONTACT_ROLES]
        if bad:
            raise InputError(None, f"unknown contact column role '{bad[0]}' (roles: {', '.join(CONTACT_ROLES)})")
        self.columns = columns

    def role_map(self, header_columns: list[str], where=None) -> dict[str, str]:
        """Resolve roles to column names for a header."""
        m = {}
        if self.layout == "liggghts":
            if len(header_columns) < len(LIGGGHTS_CONTACT_LAYOUT):
                raise InputError(self.path, f"the LIGGGHTS contact layout needs {len(LIGGGHTS_CONTACT_LAYOUT)} columns "
                                 "(compute pair/gran/local id force_normal force_tangential delta), "
                                 f"the dump has {len(header_columns)}", where)
            for pos, role in enumerate(LIGGGHTS_CONTACT_LAYOUT):
                if role is not None:
                    m[role] = header_columns[pos]
        else:
            for pos, role in enumerate(DEFAULT_CONTACT_LAYOUT):
                if pos < len(header_columns):
                    m[role] = header_columns[pos]
            if len(header_columns) < 7:  # too short for forces by position: ids (and dist) only
                for role in ("fn", "ftx", "fty", "ftz", "ftmag"):
                    m.pop(role, None)
        m.update(self.columns)
        if "fn" in self.columns:  # a signed normal force given: no vector
            for role in ("fnx", "fny", "fnz"):
                m.pop(role, None)
        elif any(r in self.columns for r in ("fnx", "fny", "fnz")):
            m.pop("fn", None)
        for role, name in self.columns.items():
            if name not in header_columns:
                raise InputError(self.path, f"column '{name}' (for {role}) is not in the dump's columns "
                                 f"({' '.join(header_columns)})", where)
        if "id1" not in m or "id2" not in m:
            raise InputError(self.path, "missing required contact columns id1, id2", where)
        return m

    def _to_frame(self, k: int, header: _Header, src: LineSource | None, data=None) -> LocalFrame:
        path = self.path
        where = f"frame {k}, timestep {header.timestep}, from line {header.line}"
        m = self.role_map(header.columns, where)
        vec = "fn" not in m and all(r in m for r in ("fnx", "fny", "fnz"))
        normal = ["fnx", "fny", "fnz"] if vec else ["fn"]
        has_f = all(r in m for r in normal + ["ftx", "fty", "ftz"])
        use_roles = (["id1", "id2"] + (["dist"] if "dist" in m else []) + (["overlap"] if "overlap" in m else [])
                     + (normal + ["ftx", "fty", "ftz"] if has_f else []))
        names = [m[r] for r in use_roles]
        if len(set(names)) != len(names):
            raise InputError(path, "two contact roles map to the same column", where)
        if header.n == 0:
            e = np.zeros(0, dtype=np.int64)
            return LocalFrame(header.timestep, header.box, e, e.copy(),
                              np.zeros(0) if "dist" in m else None,
                              np.zeros(0) if has_f and not vec else None, np.zeros((0, 3)) if has_f else None,
                              path, where, np.zeros((0, 3)) if has_f and vec else None,
                              np.zeros(0) if "overlap" in m else None)
        # ids are written as floats by compute property/local in some versions: parse as
        # float64 (exact below 2**53) and check integrality.
        if data is None:
            data = _frame_text(src, header, where)
        df = _parse_block(path, header, names, set(), where, data)
        _check_finite(path, df, names, where)
        ids = []
        for r in ("id1", "id2"):
            a = df[m[r]]
            if not np.all(a == np.rint(a)) or np.any(a < 0) or np.any(a > 2**53):
                raise InputError(path, f"contact column '{m[r]}' ({r}) holds non-integer ids", where)
            ids.append(a.astype(np.int64))
        dist = df[m["dist"]] if "dist" in m else None
        overlap = df[m["overlap"]] if "overlap" in m else None
        fn = ft = fn_vec = None
        if has_f:
            if vec:
                fn_vec = np.column_stack([df[m[r]] for r in ("fnx", "fny", "fnz")])
            else:
                fn = df[m["fn"]]
            ft = np.column_stack([df[m[r]] for r in ("ftx", "fty", "ftz")])
        return LocalFrame(header.timestep, header.box, ids[0], ids[1], dist, fn, ft, path, where, fn_vec, overlap)


def read_frame(path, select="last", **kw) -> Frame:
    """Read one frame of an atom dump (default: the last)."""
    return DumpReader(path, **kw).read(select)
