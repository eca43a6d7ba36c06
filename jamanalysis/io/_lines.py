"""Buffered line access to plain or gzip text files, frame by frame.

Frames are read as raw byte blocks of whole lines (found by counting newlines in large
chunks), which are then parsed in one call to pandas' C parser. This keeps memory to one
frame and the per-line Python work to none.
"""

from __future__ import annotations

import gzip
import os
import zlib

import numpy as np

from ..errors import InputError

CHUNK = 1 << 22


def open_binary(path: str | os.PathLike):
    """Open a file for binary reading, transparently decompressing gzip (by magic bytes)."""
    p = os.fspath(path)
    try:
        if os.path.isdir(p):
            raise InputError(p, "is a directory, not a file")
        f = open(p, "rb")
    except FileNotFoundError:
        raise InputError(p, "no such file") from None
    except PermissionError:
        raise InputError(p, "cannot be read (permission denied)") from None
    except OSError as e:
        raise InputError(p, f"cannot be opened ({e.strerror or e})") from None
    with f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(p, "rb")
    return open(p, "rb")


class LineSource:
    """Line-oriented reader over a binary stream with a large internal buffer."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._f = open_binary(path)
        self._buf = b""
        self._pos = 0
        self._eof = False
        self.lineno = 0  # number of lines consumed so far

    def close(self) -> None:
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _fill(self) -> bool:
        """Read another chunk; False at end of file."""
        if self._eof:
            return False
        try:
            data = self._f.read(CHUNK)
        except (OSError, EOFError, zlib.error) as e:
            raise InputError(self.path, f"truncated or corrupt compressed data ({e})",
                             f"after line {self.lineno}") from None
        if not data:
            self._eof = True
            return False
        self._buf = self._buf[self._pos:] + data
        self._pos = 0
        return True

    def readline(self) -> bytes | None:
        """The next line without its newline, or None at end of file."""
        while True:
            k = self._buf.find(b"\n", self._pos)
            if k >= 0:
                line = self._buf[self._pos:k]
                self._pos = k + 1
                self.lineno += 1
                return line
            if not self._fill():
                if self._pos < len(self._buf):
                    line = self._buf[self._pos:]
                    self._pos = len(self._buf)
                    self.lineno += 1
                    return line
                return None

    def block(self, n: int, keep: bool = True) -> tuple[bytes, int]:
        """The next ``n`` lines as one bytes object (or b"" if ``keep`` is False).

        Returns the block and the number of lines actually found (< n at end of file).
        """
        parts = []
        need = n
        tail_open = False  # the bytes consumed so far end inside a line
        while need > 0:
            if self._pos >= len(self._buf) and not self._fill():
                break
            buf, pos = self._buf, self._pos
            count = buf.count(b"\n", pos)
            if count >= need:
                view = np.frombuffer(buf, dtype=np.uint8, offset=pos)
                end = pos + int(np.flatnonzero(view == 10)[need - 1]) + 1
                if keep:
                    parts.append(buf[pos:end])
                self._pos = end
                need = 0
                tail_open = False
                break
            if keep:
                parts.append(buf[pos:])
            need -= count
            tail_open = not buf.endswith(b"\n")
            self._pos = len(buf)
        if need > 0 and tail_open:
            need -= 1  # the file's last line has no trailing newline
        got = n - need
        self.lineno += got
        return (b"".join(parts) if keep else b""), got
