"""Whole files or none: every output is written under a temporary name and renamed.

A writer writes to a hidden temporary file in the destination's own folder
(``.NAME.XXXXXXXX.partial.EXT``, the extension kept so that pandas, numpy and
matplotlib pick the format from it), the file is flushed to disk, and
``os.replace`` puts it under its final name in one step. A run killed at any moment
therefore leaves either the previous file, the whole new one, or no file under the
final name; a killed process can leave a ``*.partial.*`` file behind, never a
half-written file under a name a reader opens.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["replacing", "write_text", "write_json", "is_partial", "PARTIAL"]

#: The marker in the name of a file still being written.
PARTIAL = ".partial"


def is_partial(path: str | Path) -> bool:
    """Whether ``path`` is the temporary name of a file being written by :func:`replacing`."""
    name = Path(path).name
    return name.startswith(".") and (f"{PARTIAL}." in name or name.endswith(PARTIAL))


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path to write to, renamed onto ``path`` when the block ends without error.

    The temporary file is in the same folder as ``path`` (so the rename is atomic) and
    has its extension. On any exception, Ctrl-C included, it is removed and ``path``
    is left as it was.

    Example:
        >>> with replacing(out / "logs.csv") as tmp:   # doctest: +SKIP
        ...     logs.to_csv(tmp, index=False)
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f"{PARTIAL}{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as written:
            os.fsync(written.fileno())
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: str | Path, data, indent: int = 2) -> Path:
    """Write ``data`` as strict JSON (no NaN or Infinity: ``ValueError`` if any) whole or not at all."""
    return write_text(path, json.dumps(data, indent=indent, allow_nan=False))


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The process's umask, read once: files get the mode an ordinary ``open`` would give them.
_MODE = 0o666 & ~_read_umask()


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable (where the platform lets a folder be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
