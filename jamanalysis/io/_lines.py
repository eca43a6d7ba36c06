"""Access to plain or gzip text files: buffered lines frame by frame, or the whole file.

A plain file is memory-mapped: header lines are read from the map, a frame's data lines
are found by counting newlines with numpy in 4 MiB blocks of the map (0.05 s for 114 MB
on a loaded 2-core machine, against 0.17-0.21 s for reading the same bytes in chunks and
``bytes.count``) and handed to the parser as a zero-copy view (:meth:`LineSource.take`).
A gzip file is decompressed in 1 MiB chunks; a frame's data lines are joined into one
buffer (only a frame's text is held at a time). No Python code runs per data line.
:func:`read_all` is for files parsed as one piece (logs, thermo tables).
"""

from __future__ import annotations

import gzip
import mmap
import os
import zlib

import numpy as np

from .._cores import native_kernels
from ..errors import InputError

CHUNK = 1 << 22
#: Decompressed bytes read from a gzip file at a time (the buffer a frame is cut from).
GZ_CHUNK = 1 << 20


def _open_raw(p: str):
    """Open the file ``p`` for binary reading, as it is (an InputError naming it if it cannot be)."""
    try:
        if os.path.isdir(p):
            raise InputError(p, "is a directory, not a file")
        return open(p, "rb")
    except FileNotFoundError:
        raise InputError(p, "no such file") from None
    except PermissionError:
        raise InputError(p, "cannot be read (permission denied)") from None
    except OSError as e:
        raise InputError(p, f"cannot be opened ({e.strerror or e})") from None


def open_binary(path: str | os.PathLike):
    """Open a file for binary reading, transparently decompressing gzip (by magic bytes)."""
    p = os.fspath(path)
    with _open_raw(p) as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(p, "rb")
    return open(p, "rb")


def read_all(path: str | os.PathLike) -> tuple[bytes, bool]:
    """The whole file's bytes, decompressed if it is gzip (by magic bytes).

    Concatenated gzip members are joined. A gzip stream that stops short is not an error:
    what it held so far is returned, so that a cut compressed file reads like a cut plain
    one; the caller decides whether that is acceptable.

    Returns
    -------
    data, truncated
        The (uncompressed) bytes, and whether the gzip stream was cut short.

    Raises
    ------
    InputError
        The file cannot be read, its gzip data is corrupt, or non-gzip bytes follow it.
    """
    p = os.fspath(path)
    with _open_raw(p) as f:
        try:
            raw = f.read()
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


def _map(f):
    """A read-only memory map of the open plain file ``f``, or None (empty file, a pipe)."""
    try:
        if os.fstat(f.fileno()).st_size == 0:
            return None
        return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError):
        return None


class LineSource:
    """Line-oriented reader over a file: memory-mapped when plain, chunked when gzip."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._f = open_binary(path)
        self._buf = b""
        self._pos = 0
        self._base = 0  # file offset of self._buf[0]
        self._eof = False
        self.lineno = 0  # number of lines consumed so far
        self._mm = None if isinstance(self._f, gzip.GzipFile) else _map(self._f)
        if self._mm is not None:  # the whole file is the buffer
            self._buf, self._eof = self._mm, True

    @property
    def mapped(self) -> bool:
        """Whether the file is memory-mapped (plain): :meth:`take` then returns views."""
        return self._mm is not None

    def close(self) -> None:
        if self._mm is not None:
            self._buf = b""
            try:
                self._mm.close()
            except BufferError:  # a view handed out is still alive: the map goes with it
                pass
            self._mm = None
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def release(self) -> None:
        """Let the system drop the map's pages before the current position from this
        process (they stay in the page cache): a trajectory's pages would otherwise count
        in the resident memory until the whole file has been read."""
        if self._mm is not None:
            release(self._mm, 0, self._pos)

    def tell(self) -> int:
        """Offset (in the uncompressed text) of the next unread byte."""
        return self._base + self._pos

    def seek(self, offset: int, lineno: int) -> None:
        """Go to an offset previously returned by :meth:`tell` (``lineno``: the lines before it)."""
        if self._mm is not None:
            self._pos, self.lineno = offset, lineno
            return
        try:
            self._f.seek(offset)
        except (OSError, EOFError, zlib.error) as e:
            raise InputError(self.path, f"truncated or corrupt compressed data ({e})") from None
        self._buf, self._pos, self._base, self._eof = b"", 0, offset, False
        self.lineno = lineno

    def _fill(self) -> bool:
        """Read another chunk; False at end of file."""
        if self._eof:
            return False
        try:
            data = self._f.read(GZ_CHUNK)
        except (OSError, EOFError, zlib.error) as e:
            raise InputError(self.path, f"truncated or corrupt compressed data ({e})",
                             f"after line {self.lineno}") from None
        if not data:
            self._eof = True
            return False
        self._base += self._pos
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

    def _take(self, need: int, limit: int | None = None) -> tuple[int, int, int]:
        """Advance over up to ``need`` lines within the current buffer (at most ``limit``
        bytes). Returns (start, end, lines) of the consumed span; fills the buffer first
        if it is exhausted. lines == -1 signals end of file."""
        if self._pos >= len(self._buf) and not self._fill():
            return self._pos, self._pos, -1
        buf, pos = self._buf, self._pos
        end = len(buf) if limit is None else min(len(buf), pos + limit)
        if self._mm is not None:
            end, count = _nth_newline(buf, pos, end, need)
        else:
            count = buf.count(b"\n", pos, end)
            if count >= need:
                view = np.frombuffer(buf, dtype=np.uint8, count=end - pos, offset=pos)
                end = pos + int(np.flatnonzero(view == 10)[need - 1]) + 1
                count = need
        self._pos = end
        return pos, end, count

    def skip(self, n: int) -> int:
        """Skip ``n`` lines; returns how many were there (< n at end of file)."""
        need = n
        open_tail = False
        while need > 0:
            start, end, count = self._take(need)
            if count < 0:
                if open_tail:
                    need -= 1  # last line without a trailing newline
                break
            need -= count
            open_tail = end > start and self._buf[end - 1] != 10
        got = n - need
        self.lineno += got
        return got

    def take(self, n: int):
        """The next ``n`` lines as one buffer, and how many lines there were (< n at end of
        file). A view of the map for a plain file (valid while the source is open), bytes
        for a gzip file."""
        if n <= 0:
            return b"", 0
        if self._mm is not None:
            start = self._pos
            got = self.skip(n)
            return memoryview(self._mm)[start:self._pos], got
        parts = []
        need = n
        open_tail = False
        while need > 0:
            start, end, count = self._take(need)
            if count < 0:
                if open_tail:
                    need -= 1  # last line without a trailing newline
                break
            parts.append(self._buf[start:end])
            need -= count
            open_tail = end > start and self._buf[end - 1] != 10
        got = n - need
        self.lineno += got
        return b"".join(parts), got

    def take_rest(self):
        """Everything up to the end of the file as one buffer (no line counting: for a frame
        already known to be the file's last)."""
        if self._mm is not None:
            start, self._pos = self._pos, len(self._mm)
            return memoryview(self._mm)[start:]
        parts = [self._buf[self._pos:]]
        self._base += len(self._buf)
        self._buf, self._pos = b"", 0
        while not self._eof:
            try:
                data = self._f.read(GZ_CHUNK)
            except (OSError, EOFError, zlib.error) as e:
                raise InputError(self.path, f"truncated or corrupt compressed data ({e})") from None
            if not data:
                self._eof = True
                break
            self._base += len(data)
            parts.append(data)
        return b"".join(parts)


def release(mm: mmap.mmap, start: int, end: int) -> None:
    """``madvise(MADV_DONTNEED)`` on the whole pages of ``mm[start:end]`` (a read-only file
    map: the pages are read again from the page cache if touched)."""
    advise = getattr(mm, "madvise", None)
    flag = getattr(mmap, "MADV_DONTNEED", None)
    if advise is None or flag is None:
        return
    lo = -(-start // mmap.PAGESIZE) * mmap.PAGESIZE if start else 0
    hi = end // mmap.PAGESIZE * mmap.PAGESIZE
    if hi > lo:
        try:
            advise(flag, lo, hi - lo)
        except (OSError, ValueError):
            pass


def _nth_newline(buf, pos: int, end: int, need: int) -> tuple[int, int]:
    """Scan ``buf[pos:end]`` (a memory map) in blocks for up to ``need`` newlines: returns
    the offset just past the last one counted and how many were counted. Blocks start at
    64 KiB and double up to 4 MiB, so that a small frame is not scanned past by much."""
    native = native_kernels()
    if native is not None:  # memchr: 0.02 s for the 217 MB benchmark trajectory, numpy 0.15 s
        return native.newlines(buf, pos, end, need)
    # installed without the compiled kernels: numpy, block by block
    count = 0
    block = 1 << 16
    while pos < end and count < need:
        stop = min(end, pos + block)
        block = min(2 * block, CHUNK)
        view = np.frombuffer(buf, dtype=np.uint8, count=stop - pos, offset=pos)
        nl = view == 10
        k = int(np.count_nonzero(nl))
        if count + k >= need:
            return pos + int(np.flatnonzero(nl)[need - count - 1]) + 1, need
        count += k
        pos = stop
    return pos, count
