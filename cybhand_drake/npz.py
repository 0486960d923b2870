"""The project's data files: numpy ``.npz`` archives with a JSON header, no pickled objects."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from cybhand_drake.atomic import replacing
from cybhand_drake.errors import ConfigError

__all__ = ["read_npz", "write_npz"]

HEADER = "header"


def write_npz(path: str | Path, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write arrays and a JSON-serialisable header, compressed, whole or not at all; makes the folder.

    Returns:
        the file written (numpy adds ``.npz`` to a name without it).
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:
        np.savez_compressed(tmp, **{HEADER: np.array(json.dumps(header))}, **arrays)
    return path


def read_npz(path: str | Path, kind: str, fmt: str) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a file written by :func:`write_npz` whose header says ``"format": fmt``.

    Args:
        kind: what the file is, for messages ("network checkpoint", "pattern file").

    Returns:
        (header, arrays).

    Raises:
        ConfigError: the file is missing, unreadable or of another format.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{kind} not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data[HEADER]))
            arrays = {k: data[k] for k in data.files if k != HEADER}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as err:
        raise ConfigError(f"{path} is not a readable {kind} ({type(err).__name__}: {err})") from None
    if not isinstance(header, dict) or header.get("format") != fmt:
        raise ConfigError(f"{path} is not a cybhand {kind} (format {header.get('format') if isinstance(header, dict) else None!r})")
    return header, arrays
