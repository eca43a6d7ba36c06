"""How many digits a dump was written with, and the bound on the rounding it leaves:
checked against the C formats themselves (Python's % operator rounds as printf does);
frames with no atoms."""

from __future__ import annotations

import numpy as np
import pytest

from dumpgen import atom_frame_text, write
from jamanalysis.errors import InputError
from jamanalysis.io.dump import DumpReader
from jamanalysis.io.precision import _value_error, _written_digits

RNG = np.random.default_rng(7)
# coordinates of many magnitudes, both signs, as dumps have them
VALUES = np.concatenate([RNG.uniform(-60, 60, 400), RNG.uniform(0, 1, 200) * 10.0 ** RNG.integers(-6, 3, 200)])


def _tokens(fmt: str, values) -> list[bytes]:
    return [(fmt % v).encode() for v in values]


@pytest.mark.parametrize("fmt, digits", [("%g", 6), ("%.4g", 4), ("%.10g", 10), ("%.17g", 17), ("%.6e", 7),
                                         ("%20.15g", 15), ("%.3e", 4)])
def test_significant_digits_of_a_format(fmt, digits):
    d, _ = _written_digits([t.strip() for t in _tokens(fmt, VALUES)])
    assert d == digits


def test_fixed_decimals_give_the_finest_place():
    _, finest = _written_digits(_tokens("%.8f", RNG.uniform(1, 60, 300)))
    assert finest == -8


def test_zeros_nan_and_inf_say_nothing():
    assert _written_digits([b"0", b"0.0", b"-0", b"nan", b"inf"]) == (None, None)


@pytest.mark.parametrize("fmt", ["%g", "%.4g", "%.3e", "%.6f", "%.17g", "%.9g"])
def test_the_error_bound_holds_for_every_value(fmt):
    # |written - exact| <= bound(written), with the digits read off the written tokens
    text = [fmt % v for v in VALUES]
    digits, finest = _written_digits([t.encode() for t in text])
    written = np.array([float(t) for t in text])
    err = np.abs(written - VALUES)
    bound = _value_error(written, digits, finest)
    assert np.all(err <= bound)
    # and it is tight: within a factor 10 of the largest error actually made (%.17g: exact)
    if fmt != "%.17g":
        rel = err[written != 0] / bound[written != 0]
        assert rel.max() > 0.1


def _frame(fmt: str, n: int = 64, box=(0.0, 20.123456789012345)):
    x = RNG.uniform(box[0], box[1], (n, 3))
    rows = np.column_stack([np.arange(1, n + 1), np.full(n, 0.5), x])
    return atom_frame_text(0, [box[0]] * 3, [box[1]] * 3, ["id", "radius", "x", "y", "z"], rows, fmt=fmt)


@pytest.mark.parametrize("fmt, digits", [("%g", 6), ("%.17g", 17), ("%.5g", 5)])
def test_reader_reports_the_digits_of_the_coordinates(tmp_path, fmt, digits):
    p = write(tmp_path / "a.dump", _frame(fmt))
    frame, prec = next(DumpReader(p).frames_and_precision("all"))
    assert prec.digits == digits
    assert prec.box_digits == 17  # the bounds are written with %.17g (and are not round numbers)
    # the band of a pair covers the rounding of both positions: at least half a unit of the
    # last digit of the largest coordinate
    i, j = np.array([0]), np.array([1])
    band = prec.pair_band(frame.box, frame.positions[i], frame.positions[j], frame.radii[i], frame.radii[j],
                          frame.box.minimum_image(frame.positions[i] - frame.positions[j]))
    assert band[0] >= 0.5 * 10.0 ** (np.floor(np.log10(np.abs(frame.positions[:2]).max())) - digits + 1)


def test_box_bounds_written_with_g_have_six_digits(tmp_path):
    lines = _frame("%g", box=(-10.0, 10.0)).splitlines(keepends=True)
    lines[5:8] = ["-10 10\n", "-10 10\n", "-10 10\n"]  # as LIGGGHTS writes them: %g, zeros dropped
    p = write(tmp_path / "b.dump", "".join(lines))
    _, prec = next(DumpReader(p).frames_and_precision("all"))
    assert prec.box_digits == 6
    # a cell edge from -10 to 10 written with 6 digits: each bound within 5e-5, the edge 1e-4
    assert prec.cell_error[0] == pytest.approx(1e-4, rel=1e-6)


def _empty_then_full():
    empty = atom_frame_text(0, [0, 0, 0], [10, 10, 10], ["id", "radius", "x", "y", "z"], np.zeros((0, 5)))
    rows = np.array([[1, 0.5, 1, 1, 1], [2, 0.5, 1.9, 1, 1]])
    full = atom_frame_text(100, [0, 0, 0], [10, 10, 10], ["id", "radius", "x", "y", "z"], rows)
    return empty + full


@pytest.mark.parametrize("suffix", [".dump", ".dump.gz"])
def test_an_empty_frame_is_a_frame_of_no_particles_when_allowed(tmp_path, suffix):
    p = write(tmp_path / f"pour{suffix}", _empty_then_full())
    frames = list(DumpReader(p, allow_empty=True).frames("all"))
    assert [f.n for f in frames] == [0, 2]
    assert frames[0].positions.shape == (0, 3) and frames[0].box.volume == pytest.approx(1000.0)
    with pytest.raises(InputError, match="no atoms"):
        list(DumpReader(p).frames("all"))
