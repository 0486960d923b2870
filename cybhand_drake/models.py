"""Where the SDF models live and how they become a MultibodyPlant.

The models are reached by ``package://cybhand_drake/...`` URLs. The package's root is
the ``sdf/`` folder of a checkout or its copy inside an installed wheel.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import LoadModelDirectivesFromString, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.config import PlantConfig
from cybhand_drake.errors import ModelError

__all__ = ["model_digest", "models_dir", "object_names", "resolve_object", "add_scene", "make_plant", "make_model_plant"]

PACKAGE = "cybhand_drake"
HAND_DIRECTIVES = f"package://{PACKAGE}/scenes/hand.dmd.yaml"
#: Model instance name of the grasped object in every plant.
OBJECT_INSTANCE = "object"


def models_dir() -> Path:
    """The folder holding ``package.xml`` and the SDF models."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "sdf", here.parent / "sdf"):
        if (candidate / "package.xml").is_file():
            return candidate
    raise ModelError(f"model folder not found next to {here} (expected sdf/package.xml)")


def object_names() -> list[str]:
    """Names of the objects shipped in ``sdf/objects/``."""
    return sorted(p.stem for p in (models_dir() / "objects").glob("*.sdf"))


def resolve_object(name_or_path: str) -> str:
    """Turn an object name or an SDF path into a file path, or fail clearly."""
    path = Path(name_or_path)
    if path.suffix in (".sdf", ".urdf", ".xml"):
        if not path.is_file():
            raise ModelError(f"object model file not found: {path}")
        return str(path.resolve())
    shipped = models_dir() / "objects" / f"{name_or_path}.sdf"
    if not shipped.is_file():
        raise ModelError(f"unknown object {name_or_path!r}; choose one of {object_names()} or give an .sdf path")
    return str(shipped)


def model_digest(object_name: str) -> dict[str, str]:
    """SHA-256 digests of the hand's model files and of the object's, to tie results to a model.

    Returns:
        {"hand": hex digest of the hand, finger and scene files, "object": hex digest of the object file}.
    """
    root = models_dir()
    hand = hashlib.sha256()
    for name in ("cybhand.sdf", "cybhand_finger.sdf", "scenes/hand.dmd.yaml"):
        hand.update((root / name).read_bytes())
    return {"hand": hand.hexdigest(), "object": hashlib.sha256(Path(resolve_object(object_name)).read_bytes()).hexdigest()}


def add_scene(plant: MultibodyPlant, object_name: str) -> None:
    """Add the hand (palm welded to the world) and the free object to a plant.

    Raises:
        ModelError: the object is unknown, or a model file is missing or malformed.
    """
    object_file = resolve_object(object_name)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(models_dir() / "package.xml"))
    directives = LoadModelDirectivesFromString(
        f"""
directives:
- add_directives:
    file: {HAND_DIRECTIVES}
- add_model:
    name: {OBJECT_INSTANCE}
    file: {Path(object_file).as_uri()}
"""
    )
    try:
        ProcessModelDirectives(directives, plant, parser)
    except (RuntimeError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ModelError(f"cannot load the scene with object {object_name!r}: {first}") from None


def make_plant(config: PlantConfig, object_name: str, builder: DiagramBuilder) -> tuple[MultibodyPlant, SceneGraph]:
    """The simulated plant: discrete, point contact with Coulomb friction.

    Its output ports are not sampled (``use_sampled_output_ports=False``), so the
    closed loop has no abstract state and can be linearised.
    """
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step,
        contact_model="point",
        discrete_contact_approximation=config.contact_approximation,
        stiction_tolerance=config.stiction_tolerance,
        use_sampled_output_ports=False,
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    add_scene(plant, object_name)
    plant.Finalize()
    return plant, scene_graph


def make_model_plant(object_name: str) -> MultibodyPlant:
    """The controller's own model of hand and object: the same SDF, continuous, no geometry.

    The controller and the mapper compute kinematics and dynamics on this plant, never
    on the simulated one; its state has the same layout as the simulated plant's.
    """
    plant = MultibodyPlant(0.0)
    add_scene(plant, object_name)
    plant.Finalize()
    return plant
