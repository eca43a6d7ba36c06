"""LAMMPS dump readers: per-atom (``dump custom``/``atom``) and local (``dump local``) files.

Both stream frame by frame (plain text or gzip) and parse each frame's block of lines into
float64 arrays, only the columns an analysis needs. Any column order is accepted;
coordinates may be wrapped (``x``), unwrapped (``xu``), scaled (``xs``) or
scaled-unwrapped (``xsu``), with optional image flags; boxes may be orthogonal, restricted
triclinic (``xy xz yz``) or general triclinic (``abc origin``); boundary flags (``pp``,
``fm``, ...) are kept.

Parser: pyarrow's CSV reader, on the frame's lines as written by LAMMPS and LIGGGHTS (one
space between fields, with or without one after the last). It converts only the columns
asked for, yet checks that every row has as many fields as the header names (a malformed
row is an error, as with all columns parsed), parses floats correctly rounded, and can use
threads (:func:`_arrow_threads`). Measured on the 16-column, 409,600-row benchmark dump
(114 MB, loaded 2-core machine, same run): 0.44-0.8 s for the 9 columns an analysis needs,
against 1.34 s for pandas' C parser on all columns and 0.78 s with ``usecols`` (which no
longer rejects short rows); its import costs 0.07 s against pandas' 0.36-0.5 s. A frame it
refuses (several spaces between fields, tabs, a malformed row) goes to pandas' C parser
with whitespace separators, which reads what it can and words the errors.

Precision: each frame records how many significant digits its coordinates and box bounds
were written with (:class:`DumpPrecision`), from a sample of its rows, so that the
contact decisions the rounding cannot make can be counted.
"""

from __future__ import annotations

import io
import os
import re
import warnings
from collections import deque
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np

from ..box import Box
from ..errors import InputError
from ..frame import Frame
from ._lines import LineSource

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


# --------------------------------------------------------------------------- precision

_NUMBER = re.compile(rb"[-+]?(\d*)(?:\.(\d*))?(?:[eE]([-+]?\d+))?")


def _written_digits(tokens) -> tuple[int | None, int | None]:
    """(significant digits, decimal exponent of the finest last digit) over number tokens
    as written; (None, None) when none says (only zeros, nan, inf)."""
    best = None
    finest = None
    for tok in tokens:
        m = _NUMBER.fullmatch(tok)
        if m is None:
            continue
        ip, fp, ex = m.group(1), m.group(2) or b"", m.group(3)
        digits = (ip + fp).lstrip(b"0")
        if not digits:
            continue  # zero: exact however it was written
        last = -len(fp) + (int(ex) if ex else 0)
        best = len(digits) if best is None else max(best, len(digits))
        finest = last if finest is None else min(finest, last)
    return best, finest


def _value_error(x, digits: int | None, finest: int | None) -> np.ndarray:
    """Bound on |written − exact| of values written with ``digits`` significant digits,
    none finer than 10**finest: half a unit of the last digit, 0.5·10**max(E − D + 1, F)
    with E the value's decimal exponent. Right for %.Dg and %.De formats (D digits
    wherever the point is) and for %.Pf ones (a fixed last place) alike."""
    x = np.abs(np.asarray(x, dtype=np.float64))
    if digits is None:
        return np.zeros_like(x)
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(x))
    place = e - digits + 1
    if finest is not None:
        place = np.maximum(place, finest)
    out = 0.5 * 10.0 ** place * (1 + 1e-9)  # (the exponent may be one low at a power of ten)
    out[x == 0] = 0.0 if finest is None else 0.5 * 10.0 ** finest
    return out


#: float64 arithmetic on the separations (a few ulp of the coordinates and cell), counted
#: in every band
_ARITH_ULPS = 32 * np.finfo(np.float64).eps


@dataclass(frozen=True)
class DumpPrecision:
    """How finely a frame's numbers were written, and what that leaves undecided.

    A dump written with ``%g`` (LAMMPS's and LIGGGHTS's default: 6 significant digits)
    places each coordinate only within half a unit of its last digit. A pair whose centre
    distance lies that close to R_i + R_j may touch or not: :meth:`pair_band` bounds the
    error of |r_ij| − (R_i + R_j) for a pair, from the digits of the coordinates, of the
    radii (the same float format) and of the box bounds (for pairs through a periodic image).

    Attributes
    ----------
    digits
        Significant digits of the coordinates, the longest mantissa in a sample of rows
        (start, middle and end of the frame); None when the sample has no non-zero number.
    finest
        Decimal exponent of the finest last digit in the sample (a fixed ``%.Pf`` format's
        −P); None as for ``digits``.
    box_digits
        Significant digits of the box bounds (17 from LAMMPS, 6 from LIGGGHTS).
    cell_error
        (3,) bound on the error of each cell vector a, b, c that the bounds' rounding makes.
    scaled
        Whether the coordinates were written scaled (``xs``, ``xsu``): their error then
        scales with the cell.
    radius_column
        ``"radius"``, ``"diameter"`` or None (a radius given, exact).
    """

    digits: int | None
    finest: int | None
    box_digits: int
    cell_error: np.ndarray
    scaled: bool = False
    radius_column: str | None = "radius"

    def _coordinate_error(self, x: np.ndarray) -> np.ndarray:
        return _value_error(x, self.digits, self.finest)

    def _radius_error(self, r: np.ndarray) -> np.ndarray:
        if self.radius_column == "radius":
            return self._coordinate_error(r)
        if self.radius_column == "diameter":
            return 0.5 * self._coordinate_error(2.0 * np.asarray(r))
        return np.zeros_like(np.asarray(r, dtype=np.float64))

    def pair_band(self, box: Box, xi: np.ndarray, xj: np.ndarray, ri: np.ndarray, rj: np.ndarray,
                  rij: np.ndarray) -> np.ndarray:
        """(M,) bound on the error of |r_ij| − (R_i + R_j) of pairs (positions ``xi``, ``xj``,
        radii ``ri``, ``rj``, minimum-image separation ``rij``) that the rounding of the
        written numbers makes. A pair with | |r_ij| − (R_i + R_j) | within it may touch in
        the exact numbers while it does not in the written ones, or the other way round."""
        h = box.h
        hinv = np.linalg.inv(h)
        if self.scaled:
            si, sj = xi @ hinv.T, xj @ hinv.T
            es = self._coordinate_error(si) + self._coordinate_error(sj)
            dx = np.abs(h)[None] @ es[..., None]
            pos = np.sqrt(np.einsum("ij,ij->i", dx[..., 0], dx[..., 0]))
            through = np.abs(rij @ hinv.T)  # r = h u: the cell's error enters as |u|
        else:
            ex = self._coordinate_error(xi) + self._coordinate_error(xj)
            pos = np.sqrt(np.einsum("ij,ij->i", ex, ex))
            through = np.abs(np.rint((xi - xj - rij) @ hinv.T))  # the image: r = x_i − x_j − h k
        cell = through @ self.cell_error
        rad = self._radius_error(ri) + self._radius_error(rj)
        scale = np.abs(xi).max(axis=1) + np.abs(xj).max(axis=1) + through @ box.lengths
        return (pos + cell + rad + _ARITH_ULPS * scale) * (1 + 1e-6)

    def max_band(self, box: Box, positions: np.ndarray, radii: np.ndarray, cutoff: float) -> float:
        """An upper bound of :meth:`pair_band` over the pairs closer than ``cutoff``."""
        if positions.shape[0] == 0:
            return 0.0
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        big = np.maximum(np.abs(lo), np.abs(hi))
        # image index of a pair: |k_d| <= the spread of the fractional coordinates + 1, the
        # spread bounded from the positions' bounding box (s = h^-1 (x - origin) is linear)
        hinv = np.linalg.inv(box.h)
        spread = np.abs(hinv) @ (hi - lo)
        kmax = np.ceil(spread + 1.0)
        s = np.abs(hinv) @ (big + np.abs(box.origin))  # bound of |s|
        if self.scaled:
            es = 2 * self._coordinate_error(np.maximum(s, 1.0))
            pos = float(np.linalg.norm(np.abs(box.h) @ es))
            kmax = np.minimum(kmax, cutoff / box.perpendicular_widths + 1.0)
        else:
            pos = float(np.linalg.norm(2 * self._coordinate_error(big)))
        rad = 2 * float(self._radius_error(np.array([np.max(radii)]))[0])
        scale = 2 * float(big.max()) + float(kmax @ box.lengths)
        return (pos + float(kmax @ self.cell_error) + rad + _ARITH_ULPS * scale) * (1 + 1e-6)

    def record(self, ambiguous: int | None) -> dict:
        """The record's ``precision`` field."""
        return {"digits": self.digits, "box_digits": self.box_digits, "ambiguous_pairs": ambiguous}


def _sample_rows(data, width: int = 1 << 13) -> list[bytes]:
    """Whole lines from three windows of the frame's text: its start, middle and end."""
    size = len(data)
    lines = []
    for start in sorted({0, max(0, size // 2 - width // 2), max(0, size - width)}):
        chunk = bytes(data[start:start + width])
        parts = chunk.split(b"\n")
        if start > 0:
            parts = parts[1:]  # the window starts inside a line
        if start + width < size:
            parts = parts[:-1]  # and ends inside one
        lines.extend(parts)
    return lines


def _frame_precision(data, header: _Header, columns: Sequence[str], scaled: bool,
                     radius_column: str | None) -> DumpPrecision:
    """The precision of a frame's coordinates (columns ``columns``) from a sample of rows."""
    idx = [header.columns.index(c) for c in columns]
    ncol = len(header.columns)
    tokens = []
    for line in _sample_rows(data):
        words = line.split()
        if len(words) == ncol:
            tokens.extend(words[k] for k in idx)
    digits, finest = _written_digits(tokens)
    return DumpPrecision(digits, finest, header.box_digits, header.cell_error, scaled, radius_column)


# --------------------------------------------------------------------------- parsing

#: Whether pyarrow's CSV reader may use threads: None (default) decides by the load of the
#: machine (:func:`_arrow_threads`); worker processes that each parse a frame set False
#: (the processes are the parallelism).
ARROW_THREADS: bool | None = None
_IDLE_CORES: bool | None = None


def _arrow_threads() -> bool:
    """Threads only where a core is idle: on the loaded 2-core machine (load average 3.4)
    the 16-column benchmark frame parsed in 0.31-0.48 s on one thread against 0.45-1.07 s
    with pyarrow's pool, whose threads wait for cores other processes hold."""
    global _IDLE_CORES
    if ARROW_THREADS is not None:
        return ARROW_THREADS
    if _IDLE_CORES is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            cores = os.cpu_count() or 1
        try:
            busy = os.getloadavg()[0]
        except (AttributeError, OSError):
            busy = 0.0
        _IDLE_CORES = cores > 1 and busy < cores - 1.0
    return _IDLE_CORES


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


def _parse_block(path: str, header: _Header, usecols: Sequence[str], int_cols: set[str], where: str,
                 data) -> dict[str, np.ndarray]:
    """Parse the frame's data lines ``data``: the columns ``usecols`` as int64 (those in
    ``int_cols``) or float64 arrays."""
    out = _parse_arrow(data, header, usecols, int_cols)
    if out is None:
        out = _parse_pandas(path, data, header, usecols, int_cols, where)
    n = len(next(iter(out.values()))) if out else 0
    if n != header.n:
        raise InputError(path, f"expected {header.n} data lines, found {n} (blank lines?)", where)
    return out


def _arrow():
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:  # pragma: no cover - pyarrow is a dependency; pandas reads alone
        return None
    return pa, pacsv


def _parse_arrow(data, header: _Header, usecols, int_cols) -> dict[str, np.ndarray] | None:
    """The columns by pyarrow's CSV reader, or None when it refuses the text (the caller
    then asks pandas, which reads what it can and words the errors)."""
    mods = _arrow()
    if mods is None or len(data) == 0:
        return None
    pa, pacsv = mods
    head = bytes(data[:4096])
    first = head.split(b"\n", 1)[0].rstrip(b"\r")
    if not first or first[:1].isspace() or b"  " in first.rstrip(b" ") or b"\t" in first:
        return None  # not single-space separated: pandas' whitespace parsing
    names = list(header.columns)
    include = list(usecols)
    types = {c: pa.int64() if c in int_cols else pa.float64() for c in usecols}
    if first.endswith(b" "):
        # LAMMPS's local dumps end each line with a space: an empty last field, which must
        # stay empty (converted to the null type, it rejects a row with one field too many)
        names.append("\0trailing")
        include.append("\0trailing")
        types["\0trailing"] = pa.null()
    try:
        # The system allocator, not pyarrow's default (mimalloc), which on this 2-core VM
        # mapped and zeroed fresh pages over and over: reading the wide benchmark frame and
        # its contact dump took 0.96-1.83 s of system time against 0.15-0.48 s (same run).
        table = pacsv.read_csv(
            pa.BufferReader(pa.py_buffer(data)), memory_pool=pa.system_memory_pool(),
            read_options=pacsv.ReadOptions(column_names=names, use_threads=_arrow_threads()),
            parse_options=pacsv.ParseOptions(delimiter=" ", quote_char=False, double_quote=False,
                                             escape_char=False, ignore_empty_lines=True),
            convert_options=pacsv.ConvertOptions(column_types=types, include_columns=include,
                                                 null_values=[""], strings_can_be_null=False,
                                                 quoted_strings_can_be_null=False, check_utf8=False))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError, ValueError):
        return None
    out = {}
    for c in usecols:
        col = table.column(c)
        dtype = np.int64 if c in int_cols else np.float64
        a = np.empty(table.num_rows, dtype=dtype)
        k = 0
        for chunk in col.chunks:
            if chunk.null_count:
                return None
            m = len(chunk)
            # the values buffer itself (ChunkedArray.to_numpy would import pandas: 0.4 s)
            a[k:k + m] = np.frombuffer(chunk.buffers()[1], dtype=dtype, count=chunk.offset + m)[chunk.offset:]
            k += m
        out[c] = a
    return out


def _parse_pandas(path, data, header: _Header, usecols, int_cols, where) -> dict[str, np.ndarray]:
    """The columns by pandas' C parser (whitespace separators), every column parsed so that
    a row with more fields than the header names is rejected."""
    import pandas as pd  # only for text pyarrow refuses

    dtype = {c: (np.int64 if c in int_cols else np.float64) for c in usecols}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # All columns are parsed (no usecols): only then does the C parser reject a line
            # with more fields than the header names.
            df = pd.read_csv(io.BytesIO(data), sep=r"\s+", header=None, names=header.columns,
                             dtype=dtype, index_col=False, engine="c")
    except pd.errors.EmptyDataError:
        return {c: np.zeros(0, dtype=dtype[c]) for c in usecols}
    except pd.errors.ParserWarning:
        raise InputError(path, f"data lines have more fields than the {len(header.columns)} named columns", where) from None
    except pd.errors.ParserError as e:
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(e))
        if m:
            line = header.line + int(m.group(2)) - 1
            raise InputError(path, f"line has {m.group(3)} fields but the header names {m.group(1)} columns, "
                             f"i.e. more fields than named columns", f"line {line}") from None
        raise InputError(path, f"malformed data ({str(e).strip()[:80]})", where) from None
    except (ValueError, OverflowError, TypeError, Warning) as e:
        msg = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
        if "int64" in msg or "integer" in msg.lower() or "safely" in msg or "cast" in msg:
            msg = "an integer column (id, type or image flag) holds a non-integer value"
        raise InputError(path, f"malformed data ({msg[:80]})", where) from None
    return {c: df[c].to_numpy(dtype=dtype[c]) for c in usecols}


def _check_finite(path, cols: dict[str, np.ndarray], names, where):
    for c in names:
        a = cols[c]
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            k = int(np.flatnonzero(~np.isfinite(a))[0])
            what = "missing value" if np.isnan(a[k]) else "infinite value"
            raise InputError(path, f"{what} in column '{c}' (data line {k + 1} of the frame; truncated line?)", where)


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
        Columns not asked for are not converted (only checked to be there in every row).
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
