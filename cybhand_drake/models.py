"""Where the SDF models live and how they become a MultibodyPlant.

The shipped models live in the ``sdf/`` folder of a checkout or its copy inside an
installed wheel: the hands in ``sdf/hands/NAME/`` (each described by its ``hand.yaml``,
:mod:`cybhand_drake.hands`), the objects in ``sdf/objects/``.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
import hashlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pydrake.geometry import SceneGraph
from pydrake.multibody.parsing import LoadModelDirectivesFromString, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.config import PlantConfig, UncertaintyConfig
from cybhand_drake.atomic import replacing
from cybhand_drake.errors import ConfigError, ModelError
from cybhand_drake.hands import DEFAULT_HAND, HandDescription, load_hand, prepare_contacts, weld_palm
from cybhand_drake.model_files import anchor_files, chain_joints, described_order, joint_ends, read_model, write_model
from cybhand_drake.shipped import models_dir

__all__ = [
    "model_digest",
    "models_dir",
    "object_names",
    "resolve_object",
    "OBJECT_SHAPES",
    "add_scene",
    "make_plant",
    "make_model_plant",
    "draw_link_length_errors",
    "fingers_included",
    "link_lengths",
    "perturbed_models",
]

#: Model instance name of the grasped object in every plant.
OBJECT_INSTANCE = "object"


def object_names() -> list[str]:
    """Names of the objects shipped in ``sdf/objects/``."""
    return sorted(p.stem for p in (models_dir() / "objects").glob("*.sdf"))


#: Object shapes that can be given as a value → the number of sizes they take.
OBJECT_SHAPES = {"sphere": 1, "box": 3}
_VALUE_FORM = "sphere:DIAMETER[:MASS] or box:X,Y,Z[:MASS] (m, kg)"


def _object_value(value: str) -> Path:
    """The SDF of an object given as a value, ``sphere:DIAMETER[:MASS]`` or ``box:X,Y,Z[:MASS]`` [m, kg].

    Made from the shipped object of that shape (its surface properties, and its density
    when no mass is given), with the size, mass and the uniform solid's inertia about
    its centre replaced, and written once to a cache folder under a name that is the
    value's digest.

    Raises:
        ModelError: the sizes or the mass are not positive numbers, or too few or many.
    """
    shape, _, rest = value.partition(":")
    parts = rest.split(":")
    try:
        sizes = np.array([float(v) for v in parts[0].split(",")])
        mass = float(parts[1]) if len(parts) == 2 else None
    except ValueError:
        raise ModelError(f"object {value!r}: sizes and mass must be numbers, as in {_VALUE_FORM}") from None
    if len(parts) > 2 or len(sizes) != OBJECT_SHAPES[shape]:
        raise ModelError(f"object {value!r}: a {shape} takes {OBJECT_SHAPES[shape]} size(s) and an optional mass: {_VALUE_FORM}")
    if not (np.all(np.isfinite(sizes)) and np.all(sizes > 0) and np.all(sizes <= 1.0)):
        raise ModelError(f"object {value!r}: sizes must be positive and at most 1 m")
    if mass is not None and not (np.isfinite(mass) and 0 < mass <= 100.0):
        raise ModelError(f"object {value!r}: the mass must be positive and at most 100 kg")
    sdf = read_model(models_dir() / "objects" / f"{shape}.sdf")
    geometries = sdf.findall(f".//geometry/{shape}")
    if shape == "sphere":
        radius = 0.5 * sizes[0]
        volume, template_volume = 4 / 3 * np.pi * radius**3, 4 / 3 * np.pi * float(geometries[0].find("radius").text) ** 3
    else:
        volume, template_volume = float(np.prod(sizes)), float(np.prod(_numbers(geometries[0].find("size"))))
    mass_element = sdf.find(".//inertial/mass")
    mass = mass if mass is not None else float(mass_element.text) / template_volume * volume
    _set_numbers(mass_element, mass)
    if shape == "sphere":
        moments = np.full(3, 0.4 * mass * radius**2)
        for geometry in geometries:
            _set_numbers(geometry.find("radius"), radius)
    else:
        x, y, z = sizes**2
        moments = mass / 12 * np.array([y + z, x + z, x + y])
        for geometry in geometries:
            _set_numbers(geometry.find("size"), sizes)
    inertia = sdf.find(".//inertial/inertia")
    for axis, moment in zip(("ixx", "iyy", "izz"), moments):
        _set_numbers(inertia.find(axis), moment)
    text = ET.tostring(sdf, encoding="unicode")
    path = Path(tempfile.gettempdir()) / "cybhand_drake-objects" / f"{shape}-{hashlib.sha256(text.encode()).hexdigest()[:16]}.sdf"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        with replacing(path) as tmp:
            write_model(sdf, tmp)
    return path


def resolve_object(name_or_path: str) -> str:
    """Turn an object name, an SDF path or a value (``sphere:0.045``, ``box:0.05,0.04,0.03:0.06``) into a file path, or fail clearly."""
    shape = name_or_path.partition(":")[0]
    if shape in OBJECT_SHAPES and ":" in name_or_path:
        return str(_object_value(name_or_path))
    path = Path(name_or_path)
    if path.suffix in (".sdf", ".urdf", ".xml"):
        if not path.is_file():
            raise ModelError(f"object model file not found: {path}")
        return str(path.resolve())
    shipped = models_dir() / "objects" / f"{name_or_path}.sdf"
    if not shipped.is_file():
        raise ModelError(f"unknown object {name_or_path!r}; choose one of {object_names()}, give an .sdf path, or {_VALUE_FORM}")
    return str(shipped)


def model_digest(object_name: str, hand: HandDescription | str = DEFAULT_HAND) -> dict[str, str]:
    """SHA-256 digests of the hand's model files and of the object's, to tie results to a model.

    Returns:
        {"hand": hex digest of the hand's description and model files
        (:meth:`~cybhand_drake.hands.HandDescription.digest`), "object": hex digest of the object file}.
    """
    hand = _description(hand)
    return {"hand": hand.digest(), "object": hashlib.sha256(Path(resolve_object(object_name)).read_bytes()).hexdigest()}


def _description(hand: HandDescription | str) -> HandDescription:
    return hand if isinstance(hand, HandDescription) else load_hand(hand)


def add_scene(plant: MultibodyPlant, object_name: str, hand: HandDescription | str = DEFAULT_HAND, object_file: str | None = None,
              scene_graph: SceneGraph | None = None) -> None:  # fmt: skip
    """Add the hand (palm welded to the world where its description says) and the free object to a plant.

    Args:
        hand: the hand's description or a shipped hand's name; a perturbed copy from
            :func:`perturbed_models` is a description too.
        object_file: the object's SDF (default: ``resolve_object(object_name)``).
        scene_graph: the plant's SceneGraph, whose contact geometry is then made what the
            description says (:func:`~cybhand_drake.hands.prepare_contacts`); None: a
            plant without geometry.

    Raises:
        ModelError: the object or the hand is unknown, or a model file is missing or malformed.
    """
    with described_order(_description(hand)) as hand:
        _add_scene(plant, object_name, hand, object_file or resolve_object(object_name), scene_graph)


def _add_scene(plant: MultibodyPlant, object_name: str, hand: HandDescription, object_file: str, scene_graph) -> None:
    parser = Parser(plant)
    packages = parser.package_map()
    for name, folder in hand.packages:  # the description's folder wins over Drake's own entry of that name (drake_models: a download)
        if packages.Contains(name):
            packages.Remove(name)
        packages.Add(name, str(folder))
    directives = LoadModelDirectivesFromString(
        f"""
directives:
{hand.directives()}- add_model:
    name: {OBJECT_INSTANCE}
    file: {Path(object_file).as_uri()}
"""
    )
    try:
        ProcessModelDirectives(directives, plant, parser)
    except (RuntimeError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ModelError(f"cannot load the hand {hand.name!r} with object {object_name!r}: {first}") from None
    weld_palm(plant, hand)
    if scene_graph is not None:
        prepare_contacts(plant, scene_graph, hand, plant.GetModelInstanceByName(OBJECT_INSTANCE))


def make_plant(
    config: PlantConfig, object_name: str, builder: DiagramBuilder, uncertainty: UncertaintyConfig | None = None, seed: int = 0,
    hand: HandDescription | str = DEFAULT_HAND,
) -> tuple[MultibodyPlant, SceneGraph]:
    """The simulated plant: discrete, point contact with Coulomb friction.

    Its output ports are not sampled (``use_sampled_output_ports=False``), so the
    closed loop has no abstract state and can be linearised.

    Args:
        uncertainty: how the simulated plant differs from the SDF (default: not at all),
            with its random draws from ``seed`` (see :func:`perturbed_models`).
        hand: the hand's description or a shipped hand's name.
    """
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step,
        contact_model="point",
        discrete_contact_approximation=config.contact_approximation,
        stiction_tolerance=config.stiction_tolerance,
        use_sampled_output_ports=False,
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    if uncertainty is None or not uncertainty.plant_differs:
        add_scene(plant, object_name, hand, scene_graph=scene_graph)
    else:
        with perturbed_models(uncertainty, object_name, seed, hand) as (changed, object_file):
            add_scene(plant, object_name, changed, object_file, scene_graph)
    plant.Finalize()
    return plant, scene_graph


#: Stream of the scenario seed that link-length errors are drawn from (see draw_link_length_errors).
LINK_LENGTH_STREAM = 1


def link_lengths(hand: HandDescription | str = DEFAULT_HAND) -> int:
    """How many link lengths of a hand's model :func:`perturbed_models` changes, finger by finger.

    A hand whose fingers are included models (the default hand's, the three-finger
    hand's): two per finger, the proximal link (the distal joint's offset) and the
    distal link (the fingertip sphere's). A hand in one file whose links are posed in the
    model frame (the Allegro hand's), or a URDF: per finger, every offset of a link from
    the one before it along the chain after its first joint (those of zero length left
    out), then the fingertip sphere's offset in its link.

    Raises:
        ModelError: a model of neither kind.
    """
    hand = _description(hand)
    if fingers_included(hand):
        return 2 * len(hand.fingers)
    model = read_model(hand.model)
    segments = _urdf_segments(model, hand) if hand.model.suffix == ".urdf" else _chain_segments(model, hand)
    return sum(len(moved) + 1 for moved in segments)


def fingers_included(hand: HandDescription | str = DEFAULT_HAND) -> bool:
    """Whether the hand's fingers are included models (whose link lengths are two a finger, :func:`link_lengths`)."""
    return bool(list(read_model(_description(hand).model).iter("include")))


def draw_link_length_errors(uncertainty: UncertaintyConfig, seed: int, hand: HandDescription | str = DEFAULT_HAND) -> np.ndarray:
    """The relative link-length errors of a run, one per :func:`link_lengths` of the hand, finger by finger [-].

    Explicit errors are returned as given; a σ draws them from N(0, σ²) with the
    scenario seed (stream :data:`LINK_LENGTH_STREAM`), clipped to ±3σ; a σ of zero gives
    none (an empty array: the hand's model is not read).

    Raises:
        ConfigError: explicit errors of another count than the hand's.
        ModelError: errors asked of a model whose link lengths :func:`link_lengths` cannot count.
    """
    if uncertainty.link_length_error == 0.0:
        return np.zeros(0)
    count = link_lengths(hand)
    if isinstance(uncertainty.link_length_error, tuple):
        if len(uncertainty.link_length_error) != count:
            raise ConfigError(f"uncertainty.link_length_error gives {len(uncertainty.link_length_error)} errors; this hand has {count} link lengths")
        return np.array(uncertainty.link_length_error)
    sigma = uncertainty.link_length_error
    rng = np.random.default_rng([seed, LINK_LENGTH_STREAM])
    return np.clip(rng.normal(0.0, sigma, count), -3 * sigma, 3 * sigma)


def _chain_segments(model: ET.Element, hand: HandDescription) -> list[list[str]]:
    """Per finger of a one-file model, the links along its chain (palm to tip) whose offset from the link before is not zero.

    Raises:
        ModelError: a link posed relative to another frame than the model's, or a chain
            that cannot be followed from the tip link to the palm by the model's joints.
    """
    links = {link.get("name"): link for link in model.iter("link")}
    joints = {joint_ends(joint)[1]: joint for joint in model.iter("joint")}
    segments = []
    for finger in hand.fingers:
        chain = _chain_names(model, hand, finger)
        for name in chain:
            pose = links[name].find("pose")
            if pose is not None and pose.get("relative_to") not in (None, "__model__"):
                raise ModelError(f"{hand.path}: link-length errors need link poses in the model frame; {name!r} is posed relative to {pose.get('relative_to')!r}")
            pose = joints[name].find("pose")  # a joint is carried with its child link only when posed in it
            if pose is not None and pose.get("relative_to") not in (None, name):
                raise ModelError(f"{hand.path}: link-length errors need joint poses in their child link; the joint of {name!r} is posed relative to {pose.get('relative_to')!r}")
        segments.append([child for parent, child in zip(chain[:-1], chain[1:])
                         if np.linalg.norm(_link_position(links[child]) - _link_position(links[parent])) > 1e-9])  # fmt: skip
    return segments


def _chain_names(model: ET.Element, hand: HandDescription, finger) -> list[str]:
    """The links of a finger's chain in a one-file model, the first joint's child to the tip link."""
    return [joint_ends(joint)[1] for joint in chain_joints(model, hand, finger)]


def _urdf_origin(joint: ET.Element) -> np.ndarray:
    origin = joint.find("origin")
    return np.zeros(3) if origin is None else np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])


def _urdf_segments(model: ET.Element, hand: HandDescription) -> list[list[ET.Element]]:
    """Per finger of a URDF, the joints after its first whose origin (the child link's offset in its parent) is not zero."""
    return [[j for j in chain_joints(model, hand, finger)[1:] if np.linalg.norm(_urdf_origin(j)) > 1e-9] for finger in hand.fingers]


def _perturb_urdf_chain(model: ET.Element, hand: HandDescription, errors: np.ndarray) -> None:
    """Scale each finger's joint origins (:func:`_urdf_segments`) and its fingertip sphere's origin by (1 + e) in a URDF.

    A joint's origin is its child link's offset in the parent link, so the links beyond it follow.
    """
    links = {link.get("name"): link for link in model.iter("link")}
    errors = iter(errors)
    for finger, moved in zip(hand.fingers, _urdf_segments(model, hand)):
        for joint in moved:
            joint.find("origin").set("xyz", " ".join(repr(float(v)) for v in _urdf_origin(joint) * (1.0 + next(errors))))
        tip_error = next(errors)
        for element in links[finger.tip]:
            origin = element.find("origin")
            if element.tag in ("collision", "visual") and element.find("geometry/sphere") is not None and origin is not None:
                xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
                origin.set("xyz", " ".join(repr(float(v)) for v in xyz * (1.0 + tip_error)))


def _scale_urdf_values(model: ET.Element, tag: str, attribute: str, scale: float) -> None:
    """Scale attribute ``attribute`` of every ``tag`` element of a URDF (joint damping, friction coefficients)."""
    for element in model.iter(tag):
        if element.get(attribute) is not None:
            element.set(attribute, repr(float(element.get(attribute)) * scale))


def _link_position(link: ET.Element) -> np.ndarray:
    pose = link.find("pose")
    return np.zeros(3) if pose is None else _numbers(pose)[:3]


def _perturb_chain(model: ET.Element, hand: HandDescription, errors: np.ndarray) -> None:
    """Scale each finger's link offsets and its fingertip sphere's offset by (1 + e) in a one-file model.

    A link moved carries the links beyond it (their poses are in the model frame).
    """
    links = {link.get("name"): link for link in model.iter("link")}
    errors = iter(errors)
    for finger, moved in zip(hand.fingers, _chain_segments(model, hand)):
        chain = _chain_names(model, hand, finger)
        nominal = {name: _link_position(links[name]) for name in chain}
        scale = {name: next(errors) for name in moved}
        shift = np.zeros(3)
        for parent, child in zip(chain[:-1], chain[1:]):
            shift = shift + scale.get(child, 0.0) * (nominal[child] - nominal[parent])
            pose = links[child].find("pose")
            if pose is None:
                pose = ET.SubElement(links[child], "pose")
                pose.text = "0 0 0 0 0 0"
            values = _numbers(pose)
            values[:3] = nominal[child] + shift
            _set_numbers(pose, values)
        tip_error = next(errors)
        for element in links[finger.tip]:
            if element.tag in ("collision", "visual") and element.find("geometry/sphere") is not None and element.find("pose") is not None:
                _scale_pose(element.find("pose"), 1.0 + tip_error)


@contextlib.contextmanager
def perturbed_models(
    uncertainty: UncertaintyConfig, object_name: str, seed: int = 0, hand: HandDescription | str = DEFAULT_HAND
) -> Iterator[tuple[HandDescription, str]]:
    """A temporary copy of the hand's folder and of the object with the scenario's uncertainty applied to the SDF.

    Changed, in the copy only:

    - the object: mass × ``object_mass_scale``; rotational inertia about the centre of
      mass × ``object_inertia_scale``; centre of mass moved by ``object_com_offset`` in O
      (the inertia is given about it, so the body's inertia about O gains m d²);
    - friction: μ of the object's and the fingertips' surfaces × ``friction_scale``
      (Drake combines two surfaces as 2μ₁μ₂/(μ₁+μ₂), so scaling both scales the pair),
      the description's ``contact_properties`` friction too;
    - joint damping × ``joint_damping_scale``;
    - link lengths (:func:`link_lengths`) × (1 + e), e from :func:`draw_link_length_errors`:
      for fingers that are included models, finger i's proximal link (the distal
      joint's offset) and distal link (the fingertip sphere's offset), each finger in
      its own copy of the finger model; for a one-file model, its links' offsets along
      each chain and the fingertip sphere's; for a URDF, the origins of the joints
      along each chain after the first (the offsets of their child links) and the
      fingertip sphere's (a URDF's damping is its joints' ``<dynamics damping>``, its
      friction the ``drake:mu_dynamic``/``mu_static`` values of its collisions).

    Args:
        uncertainty: the scenario's uncertainty.
        object_name: an object name or SDF path (``grasp.object``).
        seed: the scenario's seed, from which the link-length errors are drawn.
        hand: the hand's description or a shipped hand's name.

    Yields:
        (the description of the changed copy of the hand, path of the object's SDF).

    Raises:
        ModelError: link-length errors asked of a model of neither kind.
        ConfigError: explicit link-length errors of another count than the hand's.
    """
    hand = _description(hand)
    if hand.model.suffix == ".xml":
        raise ModelError(f"{hand.path}: plant errors (uncertainty) are written into SDF and URDF models; the MJCF hand "
                         f"{hand.name!r} runs as its model is (a scenario without uncertainty, such as ideal)")  # fmt: skip
    errors = draw_link_length_errors(uncertainty, seed, hand)
    with tempfile.TemporaryDirectory(prefix="cybhand-plant-") as tmp:
        root = Path(tmp)
        shutil.copytree(hand.folder, root / "hand")
        changed = hand.relocated(root / "hand")
        model = read_model(hand.model)
        includes = list(model.iter("include"))
        if not includes:  # nothing is written into its packages: they stay the hand's own folders, whose meshes outlive the copy
            changed = dataclasses.replace(changed, packages=hand.packages)
            anchor_files(model, hand.model.parent)
        if hand.contact_properties is not None:  # the description's friction, for contact geometry the model gives none
            *material, mu = hand.contact_properties
            changed = dataclasses.replace(changed, contact_properties=(*material, mu * uncertainty.friction_scale))
        if includes and len(includes) != len(hand.fingers):
            raise ModelError(f"link-length errors need one included model per finger; {hand.name!r} has {len(includes)} includes")
        urdf = hand.model.suffix == ".urdf"
        if not includes and len(errors):
            (_perturb_urdf_chain if urdf else _perturb_chain)(model, hand, errors)
        if includes and not len(errors):
            errors = np.zeros(2 * len(includes))
        packages = dict(changed.packages)
        for k, include in enumerate(includes):
            uri = include.find("uri")
            package, _, relative = uri.text.removeprefix("package://").partition("/")
            if package not in packages:
                raise ModelError(f"{hand.path}: include {uri.text!r} names no package of the description")
            finger = read_model(packages[package] / relative)
            _perturb_finger(finger, uncertainty, errors[2 * k], errors[2 * k + 1], hand.fingers[k].tip.rpartition("::")[2])
            name = f"{Path(relative).stem}_{k + 1}.sdf"
            write_model(finger, packages[package] / Path(relative).with_name(name))
            uri.text = f"package://{package}/{Path(relative).with_name(name).as_posix()}"
        if urdf:
            _scale_urdf_values(model, "dynamics", "damping", uncertainty.joint_damping_scale)
            for tag in ("drake__mu_dynamic", "drake__mu_static"):
                _scale_urdf_values(model, tag, "value", uncertainty.friction_scale)
        else:
            _scale_friction(model, uncertainty.friction_scale)
            _scale_damping(model, uncertainty.joint_damping_scale)
        write_model(model, changed.model)
        obj = read_model(Path(resolve_object(object_name)))
        _perturb_object(obj, uncertainty)
        object_file = root / "perturbed_object.sdf"
        write_model(obj, object_file)
        yield changed, str(object_file)


def _numbers(element: ET.Element) -> np.ndarray:
    return np.array([float(v) for v in element.text.split()])


def _set_numbers(element: ET.Element, values) -> None:
    element.text = " ".join(repr(float(v)) for v in np.atleast_1d(values))


def _scale_friction(model: ET.Element, scale: float) -> None:
    for tag in ("drake__mu_dynamic", "drake__mu_static"):
        for element in model.iter(tag):
            _set_numbers(element, _numbers(element) * scale)


def _scale_damping(model: ET.Element, scale: float) -> None:
    for element in model.iter("damping"):
        _set_numbers(element, _numbers(element) * scale)


def _scale_pose(element: ET.Element, scale: float) -> None:
    pose = _numbers(element)
    pose[:3] *= scale
    _set_numbers(element, pose)


def _perturb_finger(finger: ET.Element, uncertainty: UncertaintyConfig, proximal: float, distal: float, tip: str) -> None:
    """An included finger model: its tip link's pose (the last joint's offset) × (1 + proximal), its spheres' × (1 + distal).

    Raises:
        ModelError: the finger model has no posed link ``tip`` with posed spheres.
    """
    _scale_friction(finger, uncertainty.friction_scale)
    _scale_damping(finger, uncertainty.joint_damping_scale)
    links = {link.get("name"): link for link in finger.iter("link")}
    spheres = [e for e in links.get(tip, []) if e.tag in ("visual", "collision") and e.find("geometry/sphere") is not None]
    if tip not in links or links[tip].find("pose") is None or not spheres or any(e.find("pose") is None for e in spheres):
        raise ModelError(f"link-length errors need the included finger's tip link {tip!r} and its spheres to be posed")
    _scale_pose(links[tip].find("pose"), 1.0 + proximal)
    for element in spheres:
        _scale_pose(element.find("pose"), 1.0 + distal)


def _perturb_object(obj: ET.Element, uncertainty: UncertaintyConfig) -> None:
    _scale_friction(obj, uncertainty.friction_scale)
    inertial = next(obj.iter("inertial"))
    mass = inertial.find("mass")
    _set_numbers(mass, _numbers(mass) * uncertainty.object_mass_scale)
    inertia = inertial.find("inertia")
    for element in inertia:
        _set_numbers(element, _numbers(element) * uncertainty.object_inertia_scale)
    pose = inertial.find("pose")
    if pose is None:
        pose = ET.SubElement(inertial, "pose")
        pose.text = "0 0 0 0 0 0"
    values = _numbers(pose)
    values[:3] += np.asarray(uncertainty.object_com_offset)
    _set_numbers(pose, values)


def make_model_plant(object_name: str, change: UncertaintyConfig | None = None, hand: HandDescription | str = DEFAULT_HAND) -> MultibodyPlant:
    """The controller's own model of hand and object: the same SDF, continuous, no geometry.

    The controller and the mapper compute kinematics and dynamics on this plant, never
    on the simulated one; its state has the same layout as the simulated plant's.

    Args:
        change: the SDF changed so (:func:`perturbed_models`; a calibration's link
            lengths, :func:`~cybhand_drake.calibration_file.model_uncertainty`); default: as it is.
        hand: the hand's description or a shipped hand's name.
    """
    plant = MultibodyPlant(0.0)
    if change is None or not change.plant_differs:
        add_scene(plant, object_name, hand)
    else:
        with perturbed_models(change, object_name, 0, hand) as (changed, object_file):
            add_scene(plant, object_name, changed, object_file)
    plant.Finalize()
    return plant
