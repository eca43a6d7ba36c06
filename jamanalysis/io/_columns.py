"""Parsing a frame's data lines into columns.

pyarrow's CSV reader parses the lines as LAMMPS and LIGGGHTS write them (one space between
fields, with or without one after the last). It parses numbers only in the columns asked
for (the others as text), yet checks that every row has as many non-empty fields as the
header names (a malformed row is an error, as with all columns parsed), rounds floats
correctly, and can use threads (:func:`_arrow_threads`). Measured on the 16-column,
409,600-row benchmark dump (114 MB, loaded 2-core machine, same run): 0.2-0.46 s for the
9 columns an analysis needs, against 1.3 s for pandas' C parser on all columns and 0.78 s
with ``usecols`` (which no longer rejects short rows); its import costs 0.07 s against
pandas' 0.36-0.5 s. A frame it refuses (several spaces between fields, tabs, a malformed
row) goes to pandas' C parser with whitespace separators, which reads what it can and
words the errors.
"""

from __future__ import annotations

import io
import os
import re
import warnings
from typing import Sequence

import numpy as np

from .._cores import native_kernels, spare_cores
from ..errors import InputError


def _arrow_threads() -> bool:
    """pyarrow's thread pool only where another core is idle now (:mod:`jamanalysis._cores`)."""
    return spare_cores() > 1


def _parse_block(path: str, header, usecols: Sequence[str], int_cols: set[str], where: str,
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


def _parse_arrow(data, header, usecols, int_cols) -> dict[str, np.ndarray] | None:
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
    # A row with a value missing between two spaces has its field count right: the compiled
    # scan for an empty field (0.015 s for the 109 MB wide frame) finds it and the others
    # columns are left unparsed; without the kernels they are read as strings whose empty
    # fields are nulls (+15 % of the parse). Either way pandas then words the error.
    native = native_kernels()
    if native is not None:
        if native.empty_field(data, 0, len(data)) >= 0:
            return None
    else:
        for c in names:
            if c not in types:
                types[c] = pa.string()
                include.append(c)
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
                                                 null_values=[""], strings_can_be_null=True,
                                                 quoted_strings_can_be_null=False, check_utf8=False))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError, ValueError):
        return None
    if any(table.column(c).null_count for c in include if c != "\0trailing"):
        return None
    out = {}
    for c in usecols:
        col = table.column(c)
        dtype = np.int64 if c in int_cols else np.float64
        a = np.empty(table.num_rows, dtype=dtype)
        k = 0
        for chunk in col.chunks:
            m = len(chunk)
            # the values buffer itself (ChunkedArray.to_numpy would import pandas: 0.4 s)
            a[k:k + m] = np.frombuffer(chunk.buffers()[1], dtype=dtype, count=chunk.offset + m)[chunk.offset:]
            k += m
        out[c] = a
    return out


def _parse_pandas(path, data, header, usecols, int_cols, where) -> dict[str, np.ndarray]:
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
    short = _short_line(data, len(header.columns))
    if short is not None:
        # pandas fills a short row's missing fields with NaN: in a column read, that is the
        # missing value reported below; in one not read it would pass unseen
        k, fields = short
        col = header.columns[fields]
        if col in usecols:
            raise InputError(path, f"missing value in column '{col}' (data line {k + 1} of the frame; "
                             "truncated line?)", where)
        raise InputError(path, f"line has {fields} fields but the header names {len(header.columns)} columns "
                         f"(no '{col}')", f"line {header.line + k}")
    return {c: df[c].to_numpy(dtype=dtype[c]) for c in usecols}


def _short_line(data, ncols: int, block: int = 1 << 22) -> tuple[int, int] | None:
    """(index, fields) of the first non-blank line of ``data`` with fewer than ``ncols``
    whitespace-separated fields, or None. Vectorised, block by block (text pyarrow
    refused only)."""
    raw = np.frombuffer(data, dtype=np.uint8)
    line0 = 0
    start = 0
    while start < raw.size:
        stop = min(raw.size, start + block)
        if stop < raw.size:
            nl = np.flatnonzero(raw[start:stop] == 10)
            stop = start + int(nl[-1]) + 1 if nl.size else raw.size
        b = raw[start:stop]
        space = (b == 32) | (b == 9) | (b == 13) | (b == 10) | (b == 11) | (b == 12)
        begins = ~space
        begins[1:] &= space[:-1]  # a field starts at a non-space after a space (or at the start)
        line = np.concatenate(([0], np.cumsum(b[:-1] == 10)))
        nlines = int(line[-1]) + 1 if b.size else 0
        counts = np.bincount(line[begins], minlength=nlines)
        bad = np.flatnonzero((counts > 0) & (counts < ncols))
        if bad.size:
            return line0 + int(bad[0]), int(counts[bad[0]])
        line0 += int(np.count_nonzero(b == 10))
        start = stop
    return None


def _check_finite(path, cols: dict[str, np.ndarray], names, where):
    for c in names:
        a = cols[c]
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            k = int(np.flatnonzero(~np.isfinite(a))[0])
            what = "missing value" if np.isnan(a[k]) else "infinite value"
            raise InputError(path, f"{what} in column '{c}' (data line {k + 1} of the frame; truncated line?)", where)
