"""Typed errors. The CLI turns :class:`InputError` into exit code 2,
:class:`BackendError` into exit code 3 and :class:`WriteError` (the system refused a
write: disk full, file-size limit, quota, read-only or unwritable place) into exit code 4,
each as one line on stderr."""

from __future__ import annotations

import errno as _errno
import os
from contextlib import contextmanager
from typing import Iterator


class JamError(Exception):
    """Base class of the errors this package raises on purpose."""


class InputError(JamError, ValueError):
    """Bad input: a file (or argument) that cannot be used as given.

    Parameters
    ----------
    source
        The file (or option) at fault.
    message
        What is wrong, in a few words.
    where
        Where in the file (``"line 12"``, ``"frame 3, timestep 2000"``), if known.
    """

    def __init__(self, source: str | os.PathLike | None, message: str, where: str | None = None):
        self.source = None if source is None else os.fspath(source)
        self.message = message
        self.where = where
        super().__init__(str(self))

    def __str__(self) -> str:
        text = self.message if self.source is None else f"{self.source}: {self.message}"
        if self.where:
            text += f" ({self.where})"
        return text


class ParameterError(InputError):
    """A bad value of a named parameter (``"n"``, ``"pressure"``, ``"max_time"``: the names
    of :class:`jamanalysis.runs.params.RunParams` and of the library's keyword arguments).

    The library names the parameter, never a command-line flag: the command line maps
    ``param`` to its option (``--max-time``) when it prints the error.

    Parameters
    ----------
    param
        The parameter's name.
    message
        What is wrong with its value.
    where
        Context, e.g. ``"stage Pf"``, if useful.
    """

    def __init__(self, param: str, message: str, where: str | None = None):
        self.param = param
        super().__init__(param, message, where)


class BackendError(JamError):
    """An engine run failed. Carries the command, directory, exit code and the engine's own
    error line."""

    def __init__(self, message: str, *, command=None, directory=None, returncode=None,
                 engine_line: str | None = None):
        self.command = command
        self.directory = directory
        self.returncode = returncode
        self.engine_line = engine_line
        text = message
        if engine_line:
            text += f": {engine_line}"
        super().__init__(text)


#: What the system says when it refuses a write, in a few words.
_REFUSALS = {
    _errno.ENOSPC: "no space left on the device",
    _errno.EFBIG: "file too large (over the file-size limit, ulimit -f)",
    _errno.EDQUOT: "disk quota exceeded",
    _errno.EROFS: "read-only file system",
    _errno.EACCES: "permission denied",
    _errno.EPERM: "operation not permitted",
}
#: The errno values of a refused write. EACCES and EPERM count only for a write (see
#: :func:`refused_write`): on a read they are bad input.
WRITE_ERRNOS = frozenset(_REFUSALS)


class WriteError(JamError):
    """The system refused to write a result (exit code 4): no space left (``ENOSPC``),
    the file-size limit (``EFBIG``, or an engine killed by ``SIGXFSZ``), a quota
    (``EDQUOT``), a read-only file system (``EROFS``) or a place without write permission
    (``EACCES``, ``EPERM``). What was written before stays as it was.

    Parameters
    ----------
    path
        The file or directory that could not be written.
    message
        What the system said, in a few words.
    errno
        The ``errno`` value, if there is one.
    """

    def __init__(self, path: str | os.PathLike | None, message: str, errno: int | None = None):
        self.path = None if path is None else os.fspath(path)
        self.message = message
        self.errno = errno
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.path}: cannot write: {self.message}" if self.path else f"cannot write: {self.message}"

    @classmethod
    def from_oserror(cls, exc: OSError, path: str | os.PathLike | None = None) -> "WriteError":
        """The :class:`WriteError` of ``exc`` (``path``: the file being written; default
        the file the error names)."""
        where = path if path is not None else (exc.filename2 or exc.filename)
        words = _REFUSALS.get(exc.errno) or (exc.strerror or type(exc).__name__).lower()
        return cls(where, words, exc.errno)


def refused_write(exc: BaseException, *, access: bool = True) -> bool:
    """Whether ``exc`` is the system refusing a write (:data:`WRITE_ERRNOS`; with
    ``access=False`` a permission error does not count: the caller cannot tell a read from
    a write)."""
    if not isinstance(exc, OSError) or exc.errno not in WRITE_ERRNOS:
        return False
    return access or exc.errno not in (_errno.EACCES, _errno.EPERM)


@contextmanager
def writing(path: str | os.PathLike) -> Iterator[None]:
    """While the body writes ``path``, a refused write (:func:`refused_write`) is raised as
    the :class:`WriteError` naming ``path``; other errors pass unchanged."""
    try:
        yield
    except OSError as e:
        if refused_write(e):
            raise WriteError.from_oserror(e, path) from None
        raise
