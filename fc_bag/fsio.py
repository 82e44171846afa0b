"""File writes that survive a crash and say when the disk is full. No rclpy.

``write_atomic`` is the one way the bag's ``metadata.yaml`` and a run's
``summary.json`` are written: a temporary file in the same directory, flushed
and fsync'ed, renamed over the target with ``os.replace``, then the directory
fsync'ed. A reader sees the old file or the new one, never a part of one.

A failed write raises :class:`WriteError`: an OSError with the cause's errno
whose one-line message names the cause (``disk full (ENOSPC)`` for a full disk,
``disk full (EDQUOT)`` for a full quota, else the system's text), the file and
what was kept.
"""

import errno
import os
from pathlib import Path

DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


def cause(err: OSError) -> str:
    """A short phrase for an OSError: ``disk full (ENOSPC)`` / ``(EDQUOT)``, else its strerror."""
    if err.errno in DISK_FULL_ERRNOS:
        return f"disk full ({errno.errorcode[err.errno]})"
    return err.strerror or str(err) or type(err).__name__


class WriteError(OSError):
    """Writing ``path`` failed with ``err``; ``kept`` says what is on disk now.

    ``errno`` is the cause's; ``str()`` is ``[Errno N] <cause> writing <path>; <kept>``.
    """

    def __init__(self, err: OSError, path: str | os.PathLike[str], kept: str):
        super().__init__(err.errno, f"{cause(err)} writing {path}; {kept}")
        self.path = Path(path)

    @property
    def disk_full(self) -> bool:
        return self.errno in DISK_FULL_ERRNOS


def write_atomic(path: str | os.PathLike[str], text: str | bytes, *, fsync: bool = True) -> None:
    """Replace ``path`` with ``text`` (str, or bytes) atomically (see the module docstring).

    ``fsync=False`` skips both fsyncs (tests, scratch files). Raises
    WriteError when the temporary file cannot be written or renamed: it is
    removed again and ``path`` is as it was.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb" if isinstance(text, bytes) else "w") as stream:
            stream.write(text)
            stream.flush()
            if fsync:
                os.fsync(stream.fileno())
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise WriteError(err, path, "nothing written: the previous file, if any, is unchanged") from err
    if fsync:
        directory = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)
