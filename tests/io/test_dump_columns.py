"""Reading only the columns asked for: rows are still checked whole (a row short of, or
with more than, the named columns is an error, read or not), and the two parsers (single
spaces; padded or tab-separated text) give the same numbers."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from dumpgen import atom_frame_text, write
from jamanalysis.errors import InputError
from jamanalysis.io.dump import DumpReader

COLS = ["id", "type", "x", "y", "z", "radius", "mass", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
        "fx", "fy", "fz"]
RNG = np.random.default_rng(3)
N = 50


def _rows():
    rows = RNG.normal(size=(N, len(COLS)))
    rows[:, 0] = np.arange(1, N + 1)
    rows[:, 1] = 1
    rows[:, 2:5] = RNG.uniform(0, 10, (N, 3))
    rows[:, 5] = 0.5
    rows[:, 6] = 1.0
    return rows


ROWS = _rows()
TEXT = (atom_frame_text(0, [0, 0, 0], [10, 10, 10], COLS, ROWS)
        + atom_frame_text(10, [0, 0, 0], [10, 10, 10], COLS, ROWS))
LINES = TEXT.splitlines(keepends=True)
FIRST = 9  # index of frame 0's first data line; frame 1's is FIRST + 9 + N


def test_only_the_fields_asked_for_are_read(tmp_path):
    p = write(tmp_path / "a.dump", TEXT)
    f = DumpReader(p, fields=("mass",)).read()
    assert f.velocities is None and f.omegas is None and f.types is None
    assert_array_equal(f.masses, ROWS[:, 6])
    assert_array_equal(f.positions, ROWS[:, 2:5])
    full = DumpReader(p).read()
    assert_array_equal(full.velocities, ROWS[:, 7:10])
    assert_array_equal(full.omegas, ROWS[:, 10:13])


@pytest.mark.parametrize("suffix", [".dump", ".dump.gz"])
@pytest.mark.parametrize("select", ["all", "last"])
@pytest.mark.parametrize("cut", [1, 2])
def test_a_row_short_of_unread_columns_is_an_error(tmp_path, suffix, select, cut):
    lines = LINES[:]
    k = FIRST + 9 + N + 7  # frame 1, its 8th data line
    lines[k] = " ".join(lines[k].split()[:-cut]) + "\n"
    p = write(tmp_path / f"short{suffix}", "".join(lines))
    with pytest.raises(InputError) as e:
        list(DumpReader(p, fields=()).frames(select))
    assert f"line {k + 1}" in str(e.value)
    assert f"{len(COLS) - cut} fields" in e.value.message


@pytest.mark.parametrize("suffix", [".dump", ".dump.gz"])
def test_a_row_with_an_extra_field_is_an_error(tmp_path, suffix):
    lines = LINES[:]
    lines[FIRST + 3] = lines[FIRST + 3].rstrip() + " 7\n"
    p = write(tmp_path / f"long{suffix}", "".join(lines))
    with pytest.raises(InputError, match="more fields"):
        list(DumpReader(p, fields=()).frames("all"))


def test_padded_and_tab_separated_text_reads_the_same_numbers(tmp_path):
    plain = DumpReader(write(tmp_path / "plain.dump", TEXT)).read()
    padded = "".join("   " + "\t".join(ln.split()) + "  \n" if len(ln.split()) == len(COLS) else ln
                     for ln in LINES)
    other = DumpReader(write(tmp_path / "padded.dump", padded)).read()
    for name in ("ids", "positions", "radii", "masses", "velocities", "omegas", "types"):
        assert_array_equal(getattr(other, name), getattr(plain, name), err_msg=name)


@pytest.mark.parametrize("column", ["omegay", "fz", "x"])
def test_a_value_missing_between_two_spaces_is_an_error(tmp_path, column):
    # the row keeps its field count for a parser that splits on single spaces
    lines = LINES[:]
    k = FIRST + 4
    words = lines[k].split()
    words[COLS.index(column)] = ""
    lines[k] = " ".join(words) + "\n"
    p = write(tmp_path / "gap.dump", "".join(lines))
    with pytest.raises(InputError):
        list(DumpReader(p, fields=()).frames("all"))
