"""Writing files so that a reader never sees half of one.

Every output of landsim (summaries, plots, frames, sheets, tables) goes
through here: it is written to a temporary file in the destination folder,
given the usual permissions (``mkstemp`` makes 0600 files), and renamed over
the destination only when complete. A failure leaves no temporary file.

:func:`folder_problem` and :func:`file_problem` say what is wrong with an
output path before anything is written (the command line checks every output
path first, so that bad input writes nothing).
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import os
import tempfile
from pathlib import Path
from typing import Iterator

__all__ = ["write_atomic", "atomic_path", "folder_problem", "file_problem", "new_run_folder"]

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to; on success it is renamed to ``path``.

    For writers that need a file name (PIL, OpenCV). The temporary file keeps
    ``path``'s suffix, so format detection by extension still works.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists."""
    while not path.exists() and path.parent != path:
        path = path.parent
    return path


def _cannot_make_in(folder: Path, what: str) -> str | None:
    """Why ``what`` ("file" or "folder") cannot be made in the existing folder
    ``folder``, or None. Tries it: makes a hidden temporary one and removes it."""
    try:
        if what == "folder":
            os.rmdir(tempfile.mkdtemp(prefix=".landsim-check-", dir=folder))
        else:
            fd, tmp = tempfile.mkstemp(prefix=".landsim-check-", dir=folder)
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        if exc.errno == errno.ENOENT:  # the folder exists: a file system such as /proc that takes no new entries
            return "this file system does not take new files or folders"
        return exc.strerror or str(exc)
    return None


def folder_problem(path: Path) -> str | None:
    """What is wrong with ``path`` as an output folder (to be created with its
    parents if missing), or None. Creates nothing."""
    try:
        if path.exists():
            if not path.is_dir():
                return "exists and is not a folder; give a folder path"
            why = _cannot_make_in(path, "file")
            return None if why is None else f"cannot write into this folder ({why})"
        base = _nearest_existing(path.parent)
        if not base.is_dir():
            return f"'{base}' is a file, not a folder"
        why = _cannot_make_in(base, "folder")
        return None if why is None else f"cannot create a folder in '{base}' ({why})"
    except OSError as exc:
        return exc.strerror or str(exc)


def file_problem(path: Path, *, new_folder: Path | None = None) -> str | None:
    """What is wrong with ``path`` as an output file, or None. Its folder must
    exist, unless it is ``new_folder`` (an output folder checked and created
    by the caller). Creates nothing."""
    try:
        if path.is_dir():
            return "is a folder; give a file name"
        parent = path.parent
        if new_folder is not None and os.path.abspath(parent) == os.path.abspath(new_folder) and not parent.exists():
            return None
        if not parent.exists():
            base = _nearest_existing(parent)
            if not base.is_dir():
                return f"'{base}' is a file, not a folder"
            return f"folder '{parent}' does not exist; create it first"
        if not parent.is_dir():
            return f"'{parent}' is a file, not a folder"
        why = _cannot_make_in(parent, "file")
        return None if why is None else f"cannot write into folder '{parent}' ({why})"
    except OSError as exc:
        return exc.strerror or str(exc)


def new_run_folder(stem: str) -> Path:
    """A folder name under ``./landsim-runs/`` that does not exist yet:
    ``STEM-YYYYmmdd-HHMMSS``, with ``-2``, ``-3``, ... if that one does (the
    default output folder of ``run`` and ``campaign``). Creates nothing."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("landsim-runs") / f"{stem}-{stamp}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out
