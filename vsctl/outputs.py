"""Output files: never overwrite without ``--force``, always write atomically."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from vsctl.errors import OutputExistsError, VsctlError


def check_output(path: Path, force: bool) -> None:
    """Refuse an existing output unless forced; refuse a missing output folder."""
    if path.is_dir():
        raise VsctlError(f"{path}: is a directory, expected an output file name")
    if path.exists() and not force:
        raise OutputExistsError(f"{path}: exists; pass --force to overwrite it")
    if not path.parent.exists():
        raise VsctlError(f"{path.parent}: output folder does not exist")


@contextlib.contextmanager
def atomic_output(path: Path, force: bool, suffix: str = ".partial") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; it replaces ``path`` only if the block ends
    without an exception, and is removed otherwise."""
    check_output(path, force)
    tmp = path.with_name(path.name + suffix)
    try:
        yield tmp
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    os.replace(tmp, path)
