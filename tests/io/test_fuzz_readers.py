"""Fuzzing the readers: every input either parses or raises :class:`InputError` — never
another exception, never a hang.

The inputs start from valid files (small cuts of the example atom and contact dumps, the
example LAMMPS log, a sweep file) and are mutated by hypothesis: cut short, lines deleted,
duplicated or swapped, tokens replaced with junk, NaN, huge numbers or nothing, tokens
added or dropped (wrong column counts), binary bytes inserted, the whole file replaced by
random bytes or emptied, and sometimes gzip-compressed (whole or cut). Each case runs
under a wall-clock limit (``setitimer``; hypothesis's deadline does not interrupt a case
that hangs). An input that breaks the rule is copied into ``tests/data/fuzz/`` by
:func:`check` and named in the failure, with its traceback.

The default suite runs a few hundred cases (seconds, derandomized: the same every time);
``-m slow`` runs more than 10,000.
"""

from __future__ import annotations

import gzip
import math
import signal
import traceback
from contextlib import contextmanager
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from jamanalysis.errors import InputError  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "data" / "example"
FUZZ = Path(__file__).resolve().parents[1] / "data" / "fuzz"
#: seconds a case may take (the largest valid seed parses in a few ms; the machine may be loaded)
LIMIT = 10.0


def _cut_dump(path: Path, rows: int, count_item: str) -> bytes:
    """The first frame of a dump with only its first ``rows`` data lines, written twice
    (two frames, the second at a later timestep)."""
    lines = path.read_bytes().splitlines(keepends=True)
    head = next(i for i, x in enumerate(lines) if x.startswith(b"ITEM: ATOMS") or x.startswith(b"ITEM: ENTRIES"))
    frame = lines[:head + 1 + rows]
    k = next(i for i, x in enumerate(frame) if x.startswith(b"ITEM: NUMBER OF " + count_item))
    frame[k + 1] = b"%d\n" % rows
    second = list(frame)
    second[1] = b"%d\n" % (int(frame[1]) + 1000)
    return b"".join(frame + second)


SWEEP = b"""# a sweep of two pressures
[run]
backend = "lammps"
method = "II"
n = 60
mu = 0.2
p0 = 1e-1
drag = 0.3
max-time = 500

[sweep]
pressure = [1e-2, 2e-2]

[seeds]
list = [1, 2, 3]
"""

SWEEP_BLOCKS = b"""[run]
n = 100
mu = 0.2

[[block]]
name = "a"
run = { method = "I" }
sweep = { pressure = [1e-2, 1e-3] }

[[block]]
name = "b"
run = { method = "II", p0 = 1e-2 }
sweep = { pressure = [1e-3] }
seeds = { count = 2 }
"""


def seeds() -> dict[str, list[bytes]]:
    return {
        "atoms": [_cut_dump(DATA / "atoms.dump", 12, b"ATOMS")],
        "contacts": [_cut_dump(DATA / "contacts.dump", 12, b"ENTRIES")],
        "log": [(DATA / "log.lammps").read_bytes()],
        "sweep": [SWEEP, SWEEP_BLOCKS],
    }


SEEDS = seeds()

# ------------------------------------------------------------------------------ the readers


def _read_atoms(path: Path) -> None:
    from jamanalysis.io.dump import DumpReader

    r = DumpReader(path)
    for frame in r.frames("all"):
        assert frame.n >= 0
    r.read("last")
    r.timesteps()


def _read_contacts(path: Path) -> None:
    from jamanalysis.io.dump import LocalDumpReader

    r = LocalDumpReader(path)
    for _ in r.frames("all"):
        pass
    r.read("last")


def _read_log(path: Path) -> None:
    from jamanalysis.io.thermo import read_log

    for run in read_log(path):
        for c in run.columns:
            run[c]


def _read_sweep(path: Path) -> None:
    from jamanalysis.runs.sweep import format_plan, load_sweep

    format_plan(load_sweep(path))


READERS = {"atoms": _read_atoms, "contacts": _read_contacts, "log": _read_log, "sweep": _read_sweep}
SUFFIX = {"atoms": ".dump", "contacts": ".dump", "log": ".lammps", "sweep": ".toml"}


class Hang(Exception):
    """A case ran past :data:`LIMIT`."""


@contextmanager
def time_limit(seconds: float):
    def ring(signum, frame):
        raise Hang(f"no answer in {seconds} s")

    old = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def check(kind: str, data: bytes, path: Path) -> str:
    """Parse ``data`` (written to ``path``) with the reader of ``kind``: ``"ok"`` or
    ``"input error"``; anything else fails the test, naming a copy of the input."""
    path.write_bytes(data)
    try:
        with time_limit(LIMIT):
            READERS[kind](path)
    except InputError as e:
        assert str(e), "an InputError without a message"
        return "input error"
    except Exception as e:  # the rule is broken: keep the input for the report
        FUZZ.mkdir(parents=True, exist_ok=True)
        # one file per reader and exception: hypothesis replays the smallest failing input last
        name = f"{kind}-{type(e).__name__}{path.suffix}"
        (FUZZ / name).write_bytes(data)
        pytest.fail(f"{kind} reader raised {type(e).__name__} (not InputError) on tests/data/fuzz/{name}:\n"
                    + "".join(traceback.format_exception(e)), pytrace=False)
    return "ok"


# ------------------------------------------------------------------------------ mutations
JUNK = [b"nan", b"NaN", b"-nan", b"inf", b"-Infinity", b"1e999", b"-1e400", b"1e-400", b"9" * 40, b"-" + b"9" * 25,
        b"", b"x", b"0x1F", b"1.2.3", b"--", b"\x00", b"\xff\xfe", b"ITEM:", b"ITEM: ATOMS", b"ITEM: TIMESTEP",
        b"\xc3\xa9", b"1_000", b"+", b".", b"e5", b"1e", b"0", b"-0", b"-1", b"2147483648", b"18446744073709551616",
        b"Step", b"Loop", b"[", b"]", b"=", b'"', b"'''", b"{", b"true", b"[1,", b"\t", b"\r", b"#"]


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True) or [b""]


@st.composite
def mutation(draw, data: bytes) -> bytes:
    op = draw(st.sampled_from(["truncate", "delete", "duplicate", "swap", "token", "add_token", "drop_token",
                               "binary", "insert_line", "replace_line"]))
    lines = _lines(data)
    i = draw(st.integers(0, len(lines) - 1))
    if op == "truncate":
        return data[:draw(st.integers(0, max(len(data) - 1, 0)))]
    if op == "delete":
        n = draw(st.integers(1, 3))
        return b"".join(lines[:i] + lines[i + n:])
    if op == "duplicate":
        n = draw(st.integers(1, 3))
        return b"".join(lines[:i + n] + lines[i:])
    if op == "swap":
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
        return b"".join(lines)
    if op == "binary":
        at = draw(st.integers(0, len(data)))
        return data[:at] + draw(st.binary(min_size=1, max_size=16)) + data[at:]
    if op == "insert_line":
        junk = b" ".join(draw(st.lists(st.sampled_from(JUNK), min_size=0, max_size=6)))
        return b"".join(lines[:i] + [junk + b"\n"] + lines[i:])
    if op == "replace_line":
        lines[i] = draw(st.sampled_from([b"\n", b" \n", b"ITEM: TIMESTEP\n", b"ITEM: NUMBER OF ATOMS\n",
                                         b"ITEM: BOX BOUNDS pp pp pp\n", b"ITEM: ATOMS id x y z radius\n",
                                         b"Step Time KinEng Press\n", b"Loop time of 1 on 1 procs\n",
                                         b"[sweep]\n", b"[[block]]\n", b"[run]\n"]))
        return b"".join(lines)
    words = lines[i].split()
    end = b"\n" if lines[i].endswith(b"\n") else b""
    if op == "token" and words:
        k = draw(st.integers(0, len(words) - 1))
        words[k] = draw(st.one_of(st.sampled_from(JUNK),
                                  st.floats(allow_nan=True, allow_infinity=True).map(lambda x: repr(x).encode()),
                                  st.integers(-(10 ** 30), 10 ** 30).map(lambda x: str(x).encode())))
    elif op == "add_token":
        words.insert(draw(st.integers(0, len(words))), draw(st.sampled_from(JUNK[:12] + [b"1", b"2.5"])))
    elif words:  # drop_token
        del words[draw(st.integers(0, len(words) - 1))]
    lines[i] = b" ".join(words) + end
    return b"".join(lines)


class Case(tuple):
    """``(bytes, gzip)``, shown by its size and a few of its bytes (a whole log in a
    failure report is too long to be of use; the input itself is written to a file)."""

    def __repr__(self) -> str:
        data, packed = self
        return f"<{len(data)} bytes{' gzip' if packed else ''}: {data[:60]!r}...>"


@st.composite
def inputs(draw, kind: str) -> tuple[bytes, bool]:
    """``(bytes, gzip)``: a mutated seed (1-4 mutations), random bytes, or an empty file."""
    shape = draw(st.sampled_from(["mutated"] * 8 + ["random", "empty"]))
    if shape == "empty":
        data = draw(st.sampled_from([b"", b"\n", b"   \n\n"]))
    elif shape == "random":
        data = draw(st.binary(max_size=512))
    else:
        data = draw(st.sampled_from(SEEDS[kind]))
        for _ in range(draw(st.integers(1, 4))):
            data = draw(mutation(data))
    packed = kind != "sweep" and draw(st.integers(0, 9)) == 0
    if packed:
        data = gzip.compress(data, mtime=0)
        if draw(st.booleans()):
            data = data[:draw(st.integers(0, len(data)))]
    return Case((data, packed))


def _run(kind: str, data: bytes, packed: bool, tmp: Path) -> str:
    return check(kind, data, tmp / f"{kind}{SUFFIX[kind]}{'.gz' if packed else ''}")


FAST = settings(max_examples=75, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
SLOW = settings(FAST, max_examples=2600, derandomize=False)


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def test_the_seeds_parse(tmp):
    """The starting points are valid: the mutations start from files that parse."""
    for kind, datas in SEEDS.items():
        for data in datas:
            assert _run(kind, data, False, tmp) == "ok", kind


@pytest.mark.parametrize("kind", sorted(READERS))
def test_the_mutated_seeds_are_mostly_rejected(kind, tmp):
    """The rule is not met by a reader that accepts anything: cuts of a file are refused
    (a dump ending inside a frame, a TOML string left open, a log cut before its first
    thermo table; a log cut inside a table is read, as the table of an unfinished run)."""
    data = SEEDS[kind][0]
    refused = sum(_run(kind, data[:len(data) * k // 20], False, tmp) == "input error" for k in range(1, 20))
    assert refused >= 2, (kind, refused)


@pytest.mark.parametrize("kind", sorted(READERS))
def test_fuzzed_inputs_parse_or_raise_input_error(kind, tmp):
    @FAST
    @given(inputs(kind))
    def case(x):
        _run(kind, *x, tmp)

    case()


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(READERS))
def test_fuzzed_inputs_parse_or_raise_input_error_at_length(kind, tmp):
    @SLOW
    @given(inputs(kind))
    def case(x):
        _run(kind, *x, tmp)

    case()


def test_a_row_short_of_unread_columns_is_refused():
    """Found by the command-line cases: a data row without its last two columns (omegay,
    omegaz) is read as a frame when those columns are not asked for (``fields=()``, as
    the analysis reads a dump), though the reader promises every column is checked to be
    in every row; with every field read it is refused."""
    from jamanalysis.io.dump import DumpReader

    path = FUZZ / "atoms-short-row.dump"
    with pytest.raises(InputError):
        DumpReader(path).read("last")
    with pytest.raises(InputError):
        DumpReader(path, fields=()).read("last")


def test_a_step_beyond_64_bits_is_an_input_error(tmp):
    """Found by fuzzing: a step of 1e30 in a thermo table (an integer, but no int64) was
    cast to garbage with a RuntimeWarning; it is refused, naming its line."""
    lines = SEEDS["log"][0].splitlines(keepends=True)
    k = next(i for i, x in enumerate(lines) if x.split()[:1] == [b"Step"]) + 2  # the table's second row
    assert lines[k].split()[0] == b"1000"
    lines[k] = lines[k].replace(b"1000", b"1000000000000000000000000000000", 1)
    path = tmp / "step.lammps"
    path.write_bytes(b"".join(lines))
    from jamanalysis.io.thermo import read_log

    with pytest.raises(InputError, match=f"line {k + 1}"):
        read_log(path)
    lines[k] = lines[k].replace(b"1000000000000000000000000000000", b"9223372036854774784", 1)  # < 2**63
    path.write_bytes(b"".join(lines))
    assert read_log(path)[0].data.iloc[1, 0] == 9223372036854774784


def test_the_time_limit_interrupts():
    """The limit that stands for "no hang" does interrupt a case that runs on."""
    with pytest.raises(Hang):
        with time_limit(0.05):
            while True:
                math.sqrt(2.0)
