"""Broken inputs through the command line: ``python -m jamanalysis.cli analyze FILE`` on a
damaged atom dump (or with a damaged ``--contacts`` dump) exits 2 with exactly one line
on stderr, ``jamanalyze: error: FILE: ...``, and no traceback.

The default cases are fixed damages of a small valid dump (each certainly invalid); the
slow test draws a few dozen more with the mutations of ``tests/io/test_fuzz_readers.py``,
and checks the command against the in-process reader: where the reader raises
``InputError`` the command exits 2 with one line; where it reads the file the command
exits 0, or 2 with one line (the analysis may refuse what the reader accepted).
"""

from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import pytest

from jamanalysis.errors import InputError

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from test_fuzz_readers import SEEDS, inputs  # noqa: E402

ATOMS = SEEDS["atoms"][0]
CONTACTS = SEEDS["contacts"][0]


def _analyze(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "jamanalysis.cli", "analyze", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def _one_error_line(p: subprocess.CompletedProcess, name: str) -> None:
    lines = p.stderr.splitlines()
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("jamanalyze: error: ") and name in lines[0], p.stderr
    assert "Traceback" not in p.stderr


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True)


def _sub(data: bytes, line: int, word: int, new: bytes) -> bytes:
    lines = _lines(data)
    words = lines[line].split()
    words[word] = new
    lines[line] = b" ".join(words) + b"\n"
    return b"".join(lines)


_LAST = len(_lines(ATOMS)) - 1  # the last atom line of the last frame
DAMAGES = {
    "empty": b"",
    "random-bytes": bytes(range(256)) * 3,
    "cut-in-the-last-frame": ATOMS[:len(ATOMS) - 200],
    "nan-coordinate": _sub(ATOMS, _LAST, 4, b"nan"),
    "huge-coordinate": _sub(ATOMS, _LAST, 5, b"1e999"),
    "junk-coordinate": _sub(ATOMS, _LAST, 6, b"1.2.3"),
    "missing-column": b"".join(_lines(ATOMS)[:_LAST] + [b" ".join(_lines(ATOMS)[_LAST].split()[:-2]) + b"\n"]),
    "bad-atom-count": _sub(ATOMS, 3, 0, b"-7"),
    "binary-in-a-coordinate": _sub(ATOMS, _LAST, 4, b"8.6\x00\xff\x8b849"),
    "cut-gzip": gzip.compress(ATOMS, mtime=0)[:-60],
}


# ("missing-column": a row short of columns the analysis does not read, omegay omegaz, once
# accepted by the atom dump reader; tests/data/fuzz/atoms-short-row.dump)
@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_a_damaged_atom_dump_is_one_error_line(damage):
    path = Path(f"{damage}.dump" + (".gz" if "gzip" in damage else ""))
    path.write_bytes(DAMAGES[damage])
    _one_error_line(_analyze(path), path.name)


@pytest.mark.parametrize("damage", ["cut", "junk-id"])
def test_a_damaged_contact_dump_is_one_error_line(damage):
    Path("atoms.dump").write_bytes(ATOMS)
    bad = CONTACTS[:len(CONTACTS) - 150] if damage == "cut" else _sub(CONTACTS, len(_lines(CONTACTS)) - 1, 0, b"x")
    Path("contacts.dump").write_bytes(bad)
    _one_error_line(_analyze("atoms.dump", "--mu", "0.2", "--contacts", "contacts.dump"), "contacts.dump")


def test_the_undamaged_dump_is_analysed():
    """The damages above are what fails: the dump they start from is analysed."""
    Path("atoms.dump").write_bytes(ATOMS)
    p = _analyze("atoms.dump", "--mu", "0.2")
    assert p.returncode == 0, p.stderr


@pytest.mark.slow
def test_fuzzed_dumps_through_the_command_line():
    from hypothesis import HealthCheck, given, settings

    from jamanalysis.io.dump import DumpReader

    outcomes = []

    @settings(max_examples=40, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(inputs("atoms"))
    def case(x):
        data, packed = x
        path = Path("fuzzed.dump.gz" if packed else "fuzzed.dump")
        path.write_bytes(data)
        try:
            DumpReader(path).read("last")
            readable = True
        except InputError:
            readable = False
        p = _analyze(path)
        assert "Traceback" not in p.stderr, p.stderr
        if readable and p.returncode == 0:
            outcomes.append("ok")
            return
        _one_error_line(p, path.name)
        outcomes.append("error")

    case()
    assert "error" in outcomes
