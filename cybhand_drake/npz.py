"""The project's data files: numpy ``.npz`` archives with a JSON header, no pickled objects."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cybhand_drake.atomic import replacing
from cybhand_drake.errors import ConfigError, shown

__all__ = ["read_npz", "write_npz"]

HEADER = "header"
#: How a zip archive, so an npz, starts: a file's local header, or the end record of an empty archive.
ZIP_STARTS = (b"PK\x03\x04", b"PK\x05\x06")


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

    Every array is read whole (its checksum checked) and must be a numeric array
    (bool, integer or float) of at least one dimension; no pickled objects are loaded.

    Raises:
        ConfigError: the file is missing, not an npz archive (a text file, an empty
            one, a ``.npy``), unreadable (damaged, cut short), of another format, or
            holds an array that is not numeric.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{kind} not found: {path}")
    try:
        with path.open("rb") as file:
            start = file.read(len(ZIP_STARTS[0]))
    except OSError as err:
        raise ConfigError(f"{path} is not a readable {kind} ({err.strerror})") from None
    if start not in ZIP_STARTS:  # np.load would read it as a .npy, or refuse it as a pickle
        raise ConfigError(f"{path} is not a {kind} (not an npz archive)")
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files") or HEADER not in data.files:
                raise ValueError("no header")
            text = data[HEADER]
            arrays = {k: data[k] for k in data.files if k != HEADER}
        if text.dtype.kind != "U" or text.ndim != 0:
            raise ValueError("the header is not text")
        header = json.loads(str(text))
    # Whatever the zip, zlib, npy and JSON decoders raise on damaged bytes (BadZipFile,
    # zlib.error, struct.error, EOFError, NotImplementedError, RecursionError, MemoryError, ...).
    except Exception as err:
        first = str(err).strip().splitlines()[0][:120] if str(err).strip() else ""
        raise ConfigError(f"{path} is not a readable {kind} ({type(err).__name__}{': ' + first if first else ''})") from None
    if not isinstance(header, dict) or header.get("format") != fmt:
        found = header.get("format") if isinstance(header, dict) else None
        raise ConfigError(f"{path} is not a cybhand {kind} (format {shown(found)})")
    for name, array in arrays.items():
        if array.dtype.kind not in "biuf" or array.ndim == 0:
            raise ConfigError(f"{path}: array {shown(name)} is not a numeric array (dtype {array.dtype}, shape {array.shape})")
    return header, arrays
