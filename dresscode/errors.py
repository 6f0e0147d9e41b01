"""The project's error types. All derive from ``Exception`` (never ``BaseException``)."""

from __future__ import annotations

import errno


class DressCodeError(Exception):
    """Base class of every error the library raises on purpose."""


class PatternError(DressCodeError, ValueError):
    """Bad sewing-pattern input, with the file, panel and edge it concerns.

    ``kind`` is a short machine-readable reason (``open_loop``, ``nan`` ...) used as the quarantine
    reason in batches; ``str(err)`` is the one-line human message, e.g.
    ``skirt.json: panel 'front' edge 3: open loop, gap 4.2 cm``.
    """

    def __init__(self, message: str, *, kind: str, source: str | None = None,
                 panel: str | None = None, edge: int | None = None):
        self.kind = kind
        self.source = source
        self.panel = panel
        self.edge = edge
        self.detail = message
        super().__init__(self._format())

    def _format(self) -> str:
        """One line: names from the file (anything) show their control characters escaped (a newline
        as \\n), as a Python literal would."""
        location = " ".join(part for part in (
            f"panel '{self.panel}'" if self.panel is not None else "",
            f"edge {self.edge}" if self.edge is not None else "") if part)
        parts = [part for part in (str(self.source) if self.source else "", location) if part]
        return _one_line(": ".join(parts + [self.detail]))


def _one_line(text: str) -> str:
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


class BodyError(DressCodeError, ValueError):
    """Bad body input (OBJ file, measurements)."""


# What the ``dresscode`` command reports as one line naming the input (exit 2): bad input, and a path
# it cannot read or write. Anything else is a bug and keeps its traceback.
REPORTED: tuple[type[Exception], ...] = (DressCodeError, ValueError, OSError)


# I/O failures that may pass when tried again (a flaky disk or network file system, a busy peer);
# every other OSError (ENOENT, EACCES, EROFS, ENOSPC, ENAMETOOLONG, ELOOP ...) fails the same way again
TRANSIENT_ERRNOS = frozenset({errno.EIO, errno.ETIMEDOUT, errno.EAGAIN, errno.EINTR, errno.EBUSY, errno.ESTALE,
                              errno.ECONNRESET, errno.ECONNREFUSED, errno.ECONNABORTED, errno.EPIPE,
                              errno.ENETDOWN, errno.ENETUNREACH, errno.ENETRESET, errno.EHOSTUNREACH})


def is_transient(err: BaseException) -> bool:
    """Whether ``err`` is an I/O or network failure that may pass when tried again."""
    if isinstance(err, (TimeoutError, ConnectionError)):
        return True
    return isinstance(err, OSError) and err.errno in TRANSIENT_ERRNOS
