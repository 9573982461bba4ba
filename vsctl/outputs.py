"""Output files: never overwrite without ``--force``, only regular files, always atomically.

A failure while writing — a full or read-only file system, a missing permission — is one
:class:`OutputError` line naming the path and the reason, and leaves nothing behind: the
temporary file beside the output is removed and the output is untouched.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from vsctl.errors import OutputExistsError, VsctlError


class OutputError(VsctlError):
    """An output cannot be written (file system full or read-only, permissions, a device)."""


def check_output(path: Path, force: bool) -> None:
    """Refuse an existing output unless forced, anything but a regular file even when forced
    (``-o /dev/sda --force`` must not replace a device node), and a missing output folder."""
    if path.is_dir():
        raise OutputError(f"{path}: is a directory, expected an output file name")
    if path.exists() and not path.is_file():
        raise OutputError(f"{path}: exists and is not a regular file (a device, pipe or "
                          "socket); vsctl writes regular files only")
    if path.exists() and not force:
        raise OutputExistsError(f"{path}: exists; pass --force to overwrite it")
    if not path.parent.exists():
        raise OutputError(f"{path.parent}: output folder does not exist")


def write_failure(path: Path, err: OSError, *temporaries: Path) -> OutputError:
    """One line for an OSError met while writing ``path`` (or its temporary files)."""
    reason = err.strerror or type(err).__name__
    mine = {str(path), *(str(t) for t in temporaries)}
    if err.filename is not None and str(err.filename) not in mine:
        return OutputError(f"{err.filename}: {reason} (while writing {path})")
    return OutputError(f"{path}: cannot be written ({reason})")


@contextlib.contextmanager
def atomic_output(path: Path, force: bool, suffix: str = ".partial") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; it replaces ``path`` only if the block ends
    without an exception, and is removed otherwise (:func:`atomic_outputs` of one)."""
    with atomic_outputs([path], force, suffix, failing=path) as (tmp,):
        yield tmp


@contextlib.contextmanager
def atomic_outputs(paths: list[Path], force: bool, suffix: str = ".partial",
                   failing: Path | None = None) -> Iterator[list[Path]]:
    """Several outputs as one: temporary paths for all, renamed into place only when every
    one was written; on any failure none is (``vsctl export``: all tables or none). An
    OSError in the block or in the renames becomes one :class:`OutputError` line naming
    ``failing`` (None: the outputs' folder)."""
    for path in paths:
        check_output(path, force)
    tmps = [p.with_name(p.name + suffix) for p in paths]
    try:
        yield tmps
        for tmp in tmps:
            if not tmp.is_file():
                raise OutputError(f"{tmp}: was not written")
        for tmp, path in zip(tmps, paths, strict=True):
            os.replace(tmp, path)
    except BaseException as err:
        for tmp in tmps:
            with contextlib.suppress(OSError):
                tmp.unlink()
        if isinstance(err, OSError):
            raise write_failure(failing or paths[0].parent, err, *paths, *tmps) from None
        raise
