"""Hand descriptions: what the library needs to know of a hand beyond its model file.

A hand is a folder holding its model (SDF, URDF, or MJCF as Drake's parser reads it) and a
``hand.yaml`` beside it::

    # one line: what the hand is (shown by ``cybhand hands``)
    name: cybhand
    model: cybhand.sdf                    # relative to this file
    packages: {cybhand: .}                # package://NAME/… → a folder, relative to this file
    palm:
      link: palm                          # the link welded to the world
      pose: {xyz: [0, 0, 0], rpy: [0, 0, 0]}   # X_WP, the palm link in the world [m, rad]
    fingers:                              # the order of every stacked vector
      - {name: finger_1, tip: finger_1::distal}   # tip: the link with the fingertip sphere
      # contact (optional): the tip link's collision geometry that touches the object, by
      # name (contact: link_3_tip_collision_1), or a sphere declared here in the tip
      # link's frame (contact: {sphere: {radius: 0.012, centre: [0, 0, 0.0267]}} [m]);
      # default: the tip link's only collision sphere
    contact_properties:                   # optional: for contact geometry the model gives none
      {stiffness: 1.0e5, dissipation: 20.0, relaxation_time: 0.002, friction: 1.0}
      # [N/m]; Hunt–Crossley [s/m] (similar, lagged); SAP's dissipation time scale [s]; μ
    collisions: tips                      # tips (default): the hand touches the object with its
                                          # fingertips only, its other collision geometry filtered;
                                          # all: every collision geometry of the model is kept
    grasp:                                # this hand's defaults of the scenario's grasp section (none: planned)
      object_position: [0.0, 0.0, 0.085]  # p_WO at rest [m]
      contact_elevation: -0.35            # [rad], one for every finger or a list per finger
      joint_guess: [0.0, -0.4, 1.6]       # one finger's joints, palm to tip, or a list per finger (default zeros) [rad]
      contact_azimuth: [0, 1.57, 3.14, -1.57]   # optional, per finger [rad]

Every path is relative to the YAML, so a copy of the folder loads anywhere. A finger is
the chain of revolute joints from the palm link to its tip link (welded links may sit
between them); its contact with the object is one sphere on the tip link. The world
frame W has z up (gravity along −z); the palm's pose in it is the description's.

Shipped hands live in ``sdf/hands/NAME/hand.yaml`` (:func:`shipped_hands`).
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, replace
from pathlib import Path

import yaml
from pydrake.geometry import (AddContactMaterial, CollisionFilterDeclaration, GeometrySet, ProximityProperties, RoleAssign,
                              Sphere)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import ModelInstanceIndex

from cybhand_drake.errors import ModelError, shown
from cybhand_drake.shipped import models_dir

__all__ = ["DEFAULT_HAND", "Finger", "HandDescription", "contact_geometry", "finger_chains", "hand_path", "load_hand", "link_body",
           "prepare_contacts", "shipped_hands", "weld_palm"]

#: The hand a scenario uses when it names none.
DEFAULT_HAND = "cybhand"
#: The file name of a hand's description inside its folder.
DESCRIPTION = "hand.yaml"
_KEYS = {"name", "model", "packages", "palm", "fingers", "grasp", "contact_properties", "collisions"}
#: The model formats a description takes: SDF, URDF, and MuJoCo's MJCF (as Drake's parser reads it).
MODEL_SUFFIXES = (".sdf", ".urdf", ".xml")
#: What ``collisions`` takes: the fingertips' contact geometry alone, or every collision geometry of the model.
COLLISIONS = ("tips", "all")
#: The keys of ``contact_properties`` and the Drake proximity properties they fill in.
CONTACT_PROPERTIES = ("stiffness", "dissipation", "relaxation_time", "friction")
_GRASP_KEYS = {"object_position", "contact_elevation", "joint_guess", "contact_azimuth"}
#: The fewest fingers and the fewest revolute joints per finger the controller works with.
#: The fewest fingers and joints a finger the controller takes: two point contacts cannot
#: hold the object's rotation about the line through them (G of 6 × 6 has rank 5).
MIN_FINGERS, MIN_JOINTS = 3, 3


@dataclass(frozen=True)
class Finger:
    """One finger of a description.

    Attributes:
        name: its name in messages and log columns (``f_NAME_x``, …).
        tip: the link that carries the fingertip sphere, scoped in the hand model
            (``finger_1::distal``, or ``link_3`` in a model without nested models).
        contact: None (the tip link's only collision sphere), the name of the tip
            link's collision geometry that touches the object, or a sphere declared in
            the description: (radius [m], centre (3,) in the tip link's frame [m]).
    """

    name: str
    tip: str
    contact: str | tuple[float, tuple[float, float, float]] | None = None


@dataclass(frozen=True)
class HandDescription:
    """A hand, read from its ``hand.yaml`` (:func:`load_hand`).

    Attributes:
        name: the hand's name; its model instance in every plant.
        summary: the description's first comment line.
        path: the YAML file (absolute).
        model: the SDF or URDF (absolute).
        packages: package name → folder (absolute), for ``package://`` URLs in the model.
        palm_link: the link welded to the world.
        palm_xyz: the palm link's position in W [m].
        palm_rpy: its roll, pitch, yaw in W [rad].
        fingers: the fingers, in the order of every stacked vector.
        object_position: the grasp's default p_WO [m], or None: the grasp is planned
            (:mod:`cybhand_drake.grasp_planner`).
        contact_elevation: (F,) the grasp's default contact elevations [rad], or None: zero.
        joint_guess: each finger's joint angles seeding the grasp's inverse kinematics
            (J_i of finger i) [rad], or None: zeros.
        contact_azimuth: (F,) directions of the contacts from the object's centre in the
            world's xy-plane [rad], or None: towards each finger's first joint.
        contact_properties: (stiffness [N/m], Hunt–Crossley dissipation [s/m] (the
            ``similar`` and ``lagged`` approximations'), relaxation time [s] (SAP's
            dissipation), Coulomb friction [-]) for contact geometry the model gives no
            point-contact stiffness, or None.
        collisions: ``tips`` (the hand's other collision geometry filtered out) or ``all``
            (:data:`COLLISIONS`).
    """

    name: str
    summary: str
    path: Path
    model: Path
    packages: tuple[tuple[str, Path], ...]
    palm_link: str
    palm_xyz: tuple[float, float, float]
    palm_rpy: tuple[float, float, float]
    fingers: tuple[Finger, ...]
    object_position: tuple[float, float, float] | None
    contact_elevation: tuple[float, ...] | None
    joint_guess: tuple[tuple[float, ...], ...] | None
    contact_azimuth: tuple[float, ...] | None
    contact_properties: tuple[float, float, float, float] | None = None
    collisions: str = "tips"

    @property
    def folder(self) -> Path:
        """The folder of the description and its model files."""
        return self.path.parent

    @property
    def finger_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fingers)

    def relocated(self, folder: Path) -> "HandDescription":
        """The same description with every path in its folder moved to ``folder`` (a changed copy of it); package folders outside it stay."""
        move = lambda p: Path(folder) / p.relative_to(self.folder) if p.is_relative_to(self.folder) else p  # noqa: E731
        return replace(self, path=move(self.path), model=move(self.model),
                       packages=tuple((name, move(p)) for name, p in self.packages))  # fmt: skip

    def directives(self) -> str:
        """Model directives (YAML text) adding the hand as a model instance named after it (the palm is welded by :func:`weld_palm`)."""
        return f"- add_model:\n    name: {self.name}\n    file: {self.model.as_uri()}\n"

    def digest(self) -> str:
        """SHA-256 of the description and of every model file in its folder (hex)."""
        h = hashlib.sha256()
        for p in sorted(self.folder.rglob("*")):
            if p.is_file() and p.suffix in (".yaml", ".sdf", ".urdf", ".xml"):
                h.update(p.relative_to(self.folder).as_posix().encode())
                h.update(p.read_bytes())
        return h.hexdigest()


def hands_dir() -> Path:
    """The folder of the shipped hands (``sdf/hands``)."""
    return models_dir() / "hands"


def shipped_hands() -> dict[str, str]:
    """Name → one-line description of every shipped hand."""
    return {p.parent.name: _summary(p) for p in sorted(hands_dir().glob(f"*/{DESCRIPTION}"))}


def hand_path(name: str) -> Path:
    """The ``hand.yaml`` of a shipped hand.

    Raises:
        ModelError: no shipped hand of that name.
    """
    path = hands_dir() / name / DESCRIPTION
    if "/" in name or not path.is_file():
        raise ModelError(f"unknown hand {name!r}: choose one of {sorted(shipped_hands())}, or give a hand.yaml path")
    return path


def load_hand(name_or_path: str | Path = DEFAULT_HAND) -> HandDescription:
    """A shipped hand by name, or a description by path (its ``hand.yaml``, or the folder holding it).

    The description is checked as data here; that its links form fingers is checked
    when a plant is built (:func:`finger_chains`).

    Raises:
        ModelError: an unknown name, a missing or malformed file, a missing model file
            or package folder, fewer than two fingers.
    """
    text = str(name_or_path)
    path = Path(text)
    if "/" not in text and path.suffix not in (".yaml", ".yml") and (hands_dir() / text / DESCRIPTION).is_file():
        path = hand_path(text)  # a shipped name, whatever folder of that name the working directory has
    elif path.is_dir():
        path = path / DESCRIPTION
    elif not (path.suffix in (".yaml", ".yml") or "/" in text):
        path = hand_path(text)
    path = path.resolve()
    if not path.is_file():
        raise ModelError(f"hand description not found: {path}")
    stat = path.stat()
    return _load(path, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _load(path: Path, mtime_ns: int, size: int) -> HandDescription:
    """The description in ``path``, read once per version of the file (its time stamp and size are the key)."""
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ModelError(f"{path}: not readable YAML ({type(err).__name__})") from None

    def fail(message):
        raise ModelError(f"{path}: {message}")

    if not isinstance(data, dict):
        fail("a hand description is a mapping of name, model, palm, fingers and grasp")
    unknown = set(data) - _KEYS
    missing = {"name", "model", "palm", "fingers"} - set(data)
    if unknown or missing:
        fail(f"unknown keys {sorted(unknown)}" if unknown else f"missing keys {sorted(missing)}")
    name = data["name"]
    if not isinstance(name, str) or not name.isidentifier():
        fail(f"name must be a plain identifier, got {shown(name)}")
    folder = path.parent

    def file(value, what, directory=False):
        if not isinstance(value, str) or not value:
            fail(f"{what} must be a path relative to the description, got {shown(value)}")
        target = (folder / value).resolve()
        if not (target.is_dir() if directory else target.is_file()):
            fail(f"{what} {value!r} not found in {folder}")
        return target

    model = file(data["model"], "model")
    if model.suffix not in MODEL_SUFFIXES:
        fail(f"model must be an SDF, URDF or MJCF file ({', '.join(MODEL_SUFFIXES)}), got {model.name}")
    packages = data.get("packages") or {}
    if not isinstance(packages, dict):
        fail("packages must map package names to folders")
    packages = tuple((str(k), file(v, f"package {k!r}", directory=True)) for k, v in packages.items())
    palm = data["palm"]
    if not isinstance(palm, dict) or not isinstance(palm.get("link"), str) or set(palm) - {"link", "pose"}:
        fail("palm must be {link: NAME, pose: {xyz: [x, y, z], rpy: [r, p, y]}}")
    pose = palm.get("pose") or {}
    if not isinstance(pose, dict) or set(pose) - {"xyz", "rpy"}:
        fail("palm.pose must be {xyz: [x, y, z], rpy: [r, p, y]}")
    xyz, rpy = (_numbers(path, f"palm.pose.{k}", pose.get(k, [0, 0, 0]), 3) for k in ("xyz", "rpy"))
    fingers = data["fingers"]
    if not isinstance(fingers, list) or not all(isinstance(f, dict) and {"name", "tip"} <= set(f) <= {"name", "tip", "contact"} for f in fingers):
        fail("fingers must be a list of {name: NAME, tip: LINK} (and optionally contact: GEOMETRY or {sphere: {radius: R, centre: [x, y, z]}})")
    fingers = tuple(Finger(str(f["name"]), str(f["tip"]), _contact(path, f["name"], f.get("contact"))) for f in fingers)
    if len(fingers) < MIN_FINGERS:
        fail(f"a hand needs at least {MIN_FINGERS} fingers (two point contacts cannot hold the object's rotation about the line through them), got {len(fingers)}")
    if len({f.name for f in fingers}) != len(fingers) or len({f.tip for f in fingers}) != len(fingers):
        fail("finger names and tip links must be distinct")
    grasp = data.get("grasp") or {}
    if not isinstance(grasp, dict) or set(grasp) - _GRASP_KEYS:
        fail(f"grasp takes {sorted(_GRASP_KEYS)}")
    guess = grasp.get("joint_guess")
    if isinstance(guess, list) and guess and all(isinstance(g, list) for g in guess):
        if len(guess) != len(fingers):
            fail(f"grasp.joint_guess needs one list per finger ({len(fingers)}), got {len(guess)}")
        guess = tuple(_numbers(path, "grasp.joint_guess", g) for g in guess)
    elif guess is not None:
        guess = (_numbers(path, "grasp.joint_guess", guess),) * len(fingers)
    azimuth = grasp.get("contact_azimuth")
    properties = data.get("contact_properties")
    if properties is not None:
        if not isinstance(properties, dict) or set(properties) != set(CONTACT_PROPERTIES):
            fail(f"contact_properties must give {', '.join(CONTACT_PROPERTIES)}, got {shown(properties)}")
        properties = _numbers(path, "contact_properties", [properties[k] for k in CONTACT_PROPERTIES], len(CONTACT_PROPERTIES))
        if min(properties) <= 0:
            fail(f"contact_properties must be positive, got {shown(data['contact_properties'])}")
    collisions = data.get("collisions", "tips")
    if collisions not in COLLISIONS:
        fail(f"collisions must be one of {', '.join(COLLISIONS)}, got {shown(collisions)}")
    return HandDescription(
        name=name,
        summary=_summary(path),
        path=path,
        model=model,
        packages=packages,
        palm_link=palm["link"],
        palm_xyz=xyz,
        palm_rpy=rpy,
        fingers=fingers,
        object_position=None if "object_position" not in grasp else _numbers(path, "grasp.object_position", grasp["object_position"], 3),
        contact_elevation=None if "contact_elevation" not in grasp else _elevation(path, grasp["contact_elevation"], len(fingers)),
        joint_guess=guess,
        contact_azimuth=None if azimuth is None else _numbers(path, "grasp.contact_azimuth", azimuth, len(fingers)),
        contact_properties=properties,
        collisions=collisions,
    )


def _contact(path: Path, finger, value):
    """A finger's ``contact``: None, a geometry name, or (radius [m], centre (3,) [m]) of a declared sphere."""
    if value is None or (isinstance(value, str) and value):
        return value
    what = f"finger {finger!r}: contact"
    sphere = value.get("sphere") if isinstance(value, dict) and set(value) == {"sphere"} else None
    if not isinstance(sphere, dict) or set(sphere) != {"radius", "centre"}:
        raise ModelError(f"{path}: {what} must be a geometry name or {{sphere: {{radius: R, centre: [x, y, z]}}}}, got {shown(value)}")
    radius = _float(sphere["radius"])
    if not isinstance(radius, (int, float)) or isinstance(radius, bool) or not math.isfinite(radius) or radius <= 0:
        raise ModelError(f"{path}: {what}.sphere.radius must be a positive number [m], got {shown(radius)}")
    return float(radius), _numbers(path, f"{what}.sphere.centre", sphere["centre"], 3)


def _numbers(path: Path, what: str, value, size: int | None = None) -> tuple[float, ...]:
    if isinstance(value, list):  # YAML 1.1 reads 1.0e5 (no sign in the exponent) as a string
        value = [_float(v) for v in value]
    ok = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok or (size is not None and len(value) != size) or not all(math.isfinite(v) for v in value):
        count = f"{size} " if size is not None else ""
        raise ModelError(f"{path}: {what} must be a list of {count}finite numbers, got {shown(value)}")
    return tuple(float(v) for v in value)


def _float(value):
    """A string that reads as a number (``1.0e5``), as that number; anything else as it is."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _elevation(path: Path, value, fingers: int) -> tuple[float, ...]:
    """(F,) elevations from one number (every finger) or a list of one per finger [rad]."""
    elevations = _numbers(path, "grasp.contact_elevation", value, fingers) if isinstance(value, list) else _numbers(path, "grasp.contact_elevation", [value], 1) * fingers
    for elevation in elevations:
        if abs(elevation) >= math.pi / 2:
            raise ModelError(f"{path}: grasp.contact_elevation must lie strictly between -pi/2 and pi/2, got {elevation}")
    return elevations


def _summary(path: Path) -> str:
    first = (path.read_text().splitlines() or [""])[0]
    return first.lstrip("# ").strip() if first.startswith("#") else path.parent.name


def finger_chains(plant, description: HandDescription) -> list[list]:
    """Each finger's revolute joints, palm to tip, in a plant holding the described hand.

    Raises:
        ModelError: a tip link that the model lacks, a chain that does not reach from
            the palm to its tip, a joint in it that is not revolute (or welded), fewer
            than three revolute joints, or fingers listed in another order than the
            model's state (the stacked vectors follow the plant's joint order).
    """
    palm = link_body(plant, description, description.palm_link, "palm link")
    inboard = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        inboard[int(joint.child_body().index())] = joint
    chains = []
    for finger in description.fingers:
        body = link_body(plant, description, finger.tip, f"tip link of finger {finger.name!r}")
        joints = []
        while body.index() != palm.index():
            joint = inboard.get(int(body.index()))
            if joint is None or joint.parent_body().index() == plant.world_body().index():
                raise ModelError(f"finger {finger.name!r}: its tip link {finger.tip!r} does not hang from the palm link {description.palm_link!r}")
            kind = joint.type_name()  # (the joint classes differ per scalar type; their names do not)
            if kind == "revolute":
                joints.append(joint)
            elif kind != "weld":
                raise ModelError(f"finger {finger.name!r}: joint {joint.name()!r} is {joint.type_name()}; fingers take revolute joints only")
            body = joint.parent_body()
        if len(joints) < MIN_JOINTS:
            raise ModelError(f"finger {finger.name!r} has {len(joints)} revolute joints; a finger needs at least {MIN_JOINTS}")
        chains.append(joints[::-1])
    if not plant.is_finalized():  # (the state's order is known once it is)
        return chains
    starts = [j.velocity_start() for chain in chains for j in chain]
    if starts != sorted(starts):
        order = sorted(description.fingers, key=lambda f: chains[description.fingers.index(f)][0].velocity_start())
        raise ModelError(f"{description.path}: list the fingers in the model's joint order: {[f.name for f in order]}")
    return chains


def weld_palm(plant, description: HandDescription) -> None:
    """Weld the hand's palm link to the world at the description's pose (before the plant is finalised).

    A model that welds the palm to the world itself (an MJCF body without a joint, as
    Drake's parser reads it) keeps its own weld, and its description gives no pose.

    Raises:
        ModelError: the model has no such link, or welds it itself and the description
            gives a pose too.
    """
    palm = link_body(plant, description, description.palm_link, "palm link")
    X_WP = RigidTransform(RollPitchYaw(description.palm_rpy), list(description.palm_xyz))
    welded = [plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).child_body().index() == palm.index()]
    if welded and welded[0].parent_body().index() == plant.world_body().index():  # an MJCF body without a joint
        if not X_WP.IsExactlyIdentity():
            raise ModelError(f"{description.path}: the model welds the palm {description.palm_link!r} to the world itself "
                             "(an MJCF body without a joint): pose it there, and leave palm.pose out")  # fmt: skip
        return
    plant.WeldFrames(plant.world_frame(), palm.body_frame(), X_WP)


def link_body(plant, description: HandDescription, scoped: str, what: str):
    """The body of a link named in the description (``finger_1::distal``: scoped in the hand's model instance).

    Raises:
        ModelError: the model has no such link (``what`` says which, for the message).
    """
    prefix, _, link = scoped.rpartition("::")
    instance_name = f"{description.name}::{prefix}" if prefix else description.name
    if not plant.HasModelInstanceNamed(instance_name) or not plant.HasBodyNamed(link, plant.GetModelInstanceByName(instance_name)):
        raise ModelError(f"{description.path}: {what} {scoped!r} is not a link of the model {description.model.name}")
    return plant.GetBodyByName(link, plant.GetModelInstanceByName(instance_name))


def contact_geometry(plant, inspector, description: HandDescription, finger: Finger):
    """The collision geometry of a finger's tip link that touches the object: its GeometryId.

    The one its ``contact`` names (a declared sphere is registered under
    ``FINGER_contact``), or the tip link's only collision sphere.

    Raises:
        ModelError: the named geometry is not on the tip link, or the tip link has no
            collision sphere or more than one, and none is named.
    """
    body = link_body(plant, description, finger.tip, f"tip link of finger {finger.name!r}")
    ids = plant.GetCollisionGeometriesForBody(body)
    named = {inspector.GetName(g).rpartition("::")[2]: g for g in ids}
    wanted = _declared_name(finger) if isinstance(finger.contact, tuple) else finger.contact
    if wanted is not None:
        if wanted not in named:
            raise ModelError(f"{description.path}: finger {finger.name!r}: contact geometry {wanted!r} is not on its tip link "
                             f"{finger.tip!r}, whose collision geometries are {sorted(named)}")  # fmt: skip
        return named[wanted]
    spheres = [name for name, g in named.items() if isinstance(inspector.GetShape(g), Sphere)]
    if len(spheres) != 1:
        raise ModelError(f"{description.path}: the tip link {finger.tip!r} of finger {finger.name!r} has {len(spheres)} collision spheres "
                         f"{sorted(spheres)}: name the one that touches the object (contact: NAME), or declare one "
                         "(contact: {sphere: {radius: R, centre: [x, y, z]}})")  # fmt: skip
    return named[spheres[0]]


def _declared_name(finger: Finger) -> str:
    return f"{finger.name}_contact"


def prepare_contacts(plant, scene_graph, description: HandDescription, object_instance) -> None:
    """Make the described hand's contact geometry what the description says, before the plant is finalised.

    - each declared fingertip sphere is registered on its tip link;
    - a fingertip's contact geometry without ``drake:point_contact_stiffness`` takes the
      description's ``contact_properties`` (stiffness, Hunt–Crossley dissipation,
      relaxation time and friction; the parser's default friction is not the maker's);
    - under ``collisions: tips``, every other collision geometry of the hand is filtered
      against everything: the hand touches the object with its fingertips only.

    Raises:
        ModelError: a contact geometry cannot be found (:func:`contact_geometry`), or it
            has no contact properties and the description gives none.
    """
    inspector = scene_graph.model_inspector()
    finger_chains(plant, description)  # the fingers first: their links are what the contacts hang on
    tips = []
    for finger in description.fingers:
        if isinstance(finger.contact, tuple):
            radius, centre = finger.contact
            body = link_body(plant, description, finger.tip, f"tip link of finger {finger.name!r}")
            plant.RegisterCollisionGeometry(body, RigidTransform(list(centre)), Sphere(radius), _declared_name(finger), ProximityProperties())
        gid = contact_geometry(plant, inspector, description, finger)
        if not inspector.GetProximityProperties(gid).HasProperty("material", "point_contact_stiffness"):
            if description.contact_properties is None:
                raise ModelError(f"{description.path}: the contact geometry {inspector.GetName(gid)!r} of finger {finger.name!r} has no "
                                 "drake:point_contact_stiffness: give the description contact_properties: "
                                 "{stiffness: N/m, dissipation: s/m, relaxation_time: s, friction: μ}")  # fmt: skip
            stiffness, dissipation, relaxation, mu = description.contact_properties
            properties = ProximityProperties()
            AddContactMaterial(dissipation=dissipation, point_stiffness=stiffness, friction=CoulombFriction(mu, mu), properties=properties)
            properties.AddProperty("material", "relaxation_time", relaxation)
            scene_graph.AssignRole(plant.get_source_id(), gid, properties, RoleAssign.kReplace)
        tips.append(gid)
    if description.collisions == "tips":
        instances = [ModelInstanceIndex(i) for i in range(plant.num_model_instances())
                     if plant.GetModelInstanceName(ModelInstanceIndex(i)).split("::")[0] == description.name]  # its nested models too
        hand_geometries = [g for instance in instances for index in plant.GetBodyIndices(instance)
                           for g in plant.GetCollisionGeometriesForBody(plant.get_body(index))]  # fmt: skip
        others = [g for g in hand_geometries if g not in tips]
        everything = hand_geometries + [g for index in plant.GetBodyIndices(object_instance)
                                        for g in plant.GetCollisionGeometriesForBody(plant.get_body(index))]  # fmt: skip
        if others:
            scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(others), GeometrySet(everything)))
