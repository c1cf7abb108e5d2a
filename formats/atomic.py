"""Atomic writes: a reader never sees a half-written file or folder."""

from __future__ import annotations

import os
import tempfile


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file in the same
    folder and a rename; on failure the old file, if any, is untouched."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_bytes_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=folder)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class OutputExistsError(FileExistsError):
    """An output folder exists and is not empty (pass force to replace it)."""


def check_output_folder(out_dir, force: bool) -> None:
    """Raise ``OutputExistsError`` if ``out_dir`` exists and is a file, or a
    non-empty folder while ``force`` is false."""
    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir):
        if not os.path.isdir(out_dir):
            raise OutputExistsError(f"{out_dir} exists and is not a folder")
        if os.listdir(out_dir) and not force:
            raise OutputExistsError(f"{out_dir} exists and is not empty; use --force to replace it")


def temporary_folder_beside(out_dir) -> str:
    """A new empty folder next to ``out_dir`` to build it in, hidden by a
    leading dot; pass it to ``install_folder`` when complete."""
    out_dir = os.path.abspath(os.fspath(out_dir))
    parent = os.path.dirname(out_dir)
    os.makedirs(parent, exist_ok=True)
    return tempfile.mkdtemp(prefix=f".{os.path.basename(out_dir)}.partial-", dir=parent)


def install_folder(tmp, out_dir) -> None:
    """Move the finished folder ``tmp`` to ``out_dir``, replacing what is
    there: the old folder is renamed aside first and deleted last, so at any
    moment ``out_dir`` is either the old or the new folder, never a mix."""
    import shutil

    out_dir = os.path.abspath(os.fspath(out_dir))
    old = None
    if os.path.exists(out_dir):
        old = tempfile.mkdtemp(
            prefix=f".{os.path.basename(out_dir)}.old-", dir=os.path.dirname(out_dir)
        )
        os.rmdir(old)
        os.rename(out_dir, old)
    os.chmod(tmp, 0o777 & ~_umask())
    os.rename(tmp, out_dir)
    if old:
        shutil.rmtree(old)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
