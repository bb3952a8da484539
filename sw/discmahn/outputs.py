"""Outputs that are never half-written: a run builds its folder beside `--out` and swaps it in.

A failed or interrupted run leaves the previous result whole, and files of an earlier, larger run
never stay beside a new one. The checks that can fail (`--out` is a file, its parent cannot be
written) run before any work, so the user hears of them at once.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from discmahn.errors import InputError


def check_out_folder(out: Path) -> None:
    """InputError unless `out` can become a results folder (checked before the work starts)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    _check_parent(out)


def _check_parent(out: Path) -> None:
    """The folder `out` goes into exists (made if need be) and can be written."""
    parent = out.resolve().parent
    if not parent.exists():
        try:
            parent.mkdir(parents=True)
        except OSError as exc:
            raise InputError(f"--out {out}: cannot create {parent} ({exc.strerror})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"--out {out}: cannot write into {parent}")


@contextmanager
def fresh_folder(out: Path) -> Iterator[Path]:
    """A temporary folder beside `out`; when the block ends without error it replaces `out`."""
    check_out_folder(out)
    parent = out.resolve().parent
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=parent))
        os.replace(out, old / out.name)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def check_out_file(out: Path) -> None:
    """InputError unless a file can be written at `out` (checked before the work starts)."""
    if out.is_dir():
        raise InputError(f"--out {out}: is a folder, expected a file name")
    _check_parent(out)


@contextmanager
def fresh_file(out: Path) -> Iterator[Path]:
    """A temporary file beside `out` that replaces it when the block ends without error."""
    check_out_file(out)
    fd, name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=out.suffix, dir=out.resolve().parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)
