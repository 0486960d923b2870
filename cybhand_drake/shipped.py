"""Where the shipped files live (the models' folder, the scenarios), their names, descriptions, and how a name or a path becomes a file.

Each shipped YAML file's first line is a ``# description`` comment; a name is the file's stem.
"""

from __future__ import annotations

from pathlib import Path

from cybhand_drake.errors import ConfigError, ModelError

__all__ = ["SCENARIOS_DIR", "descriptions", "models_dir", "scenario_path", "shipped_file"]

#: The folder of the shipped scenarios (``cybhand_drake/scenarios/NAME.yaml``).
SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"


def models_dir() -> Path:
    """The models' root: the folder holding ``package.xml`` (its marker), ``hands/`` and ``objects/``."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "sdf", here.parent / "sdf"):
        if (candidate / "package.xml").is_file():
            return candidate
    raise ModelError(f"model folder not found next to {here} (expected sdf/package.xml)")


def scenario_path(name_or_path: str) -> Path:
    """The file of a shipped scenario name, or the given path.

    Raises:
        ConfigError: neither a shipped name nor an existing file.
    """
    return shipped_file(SCENARIOS_DIR, name_or_path, "scenario")


def descriptions(folder: Path) -> dict[str, str]:
    """Name → one-line description (the file's first comment line) of every ``*.yaml`` in ``folder``."""
    return {p.stem: (p.read_text().splitlines() or [""])[0].lstrip("# ").strip() for p in sorted(folder.glob("*.yaml"))}


def shipped_file(folder: Path, name_or_path: str, kind: str) -> Path:
    """The file of a shipped name in ``folder``, or the given path.

    Args:
        kind: what the file holds ("scenario", "study"), for the message.

    Raises:
        ConfigError: neither a shipped name nor an existing file.
    """
    shipped = folder / f"{name_or_path}.yaml"
    if "/" not in str(name_or_path) and shipped.is_file():
        return shipped
    path = Path(name_or_path)
    if path.is_file():
        return path
    raise ConfigError(f"unknown {kind} {str(name_or_path)!r}: not a file, nor one of {sorted(descriptions(folder))}")
