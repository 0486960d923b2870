"""The hand and object as the controller sees them: indices, contact geometry, kinematics.

Everything here is derived from a MultibodyPlant built from the SDF (no link length,
radius or mass is repeated in Python). ``ContactGeometry`` is read once from the
simulated plant's SceneGraph; ``HandModel`` evaluates kinematics on any plant built
from the same scene, in float or AutoDiffXd.

Which links are the palm and the fingertips is the hand's description
(:mod:`cybhand_drake.hands`); F is its number of fingers, finger i of J_i ≥ 3 revolute
joints, and every stacked vector runs finger by finger in the description's order.

Slots: the compiled kernels and the per-finger arrays (κ_i as (F, 3, J)) give every
finger J = max J_i joint slots. A finger of fewer joints fills its last J_i slots and
is padded in front by fixed slots: a joint of zero axis and angle at its base, which
moves nothing and weighs nothing (:meth:`HandModel.padded`, :meth:`HandModel.unpadded`).
A hand of even joint counts has no padding, and its slot vectors are its joint vectors.

Frames: W world (for the default hand the palm frame: palm top face at z = 0, fingers
along ±x, ±y); O the object's body frame, at its centre of mass; Tip_i the distal link
of finger i (the child link of its last joint); S_i the centre of its fingertip sphere;
C_i the contact point.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context

from cybhand_drake.errors import ModelError
from cybhand_drake.grasp_math import grasp_map, solve
from cybhand_drake.hands import DEFAULT_HAND, HandDescription, contact_geometry, finger_chains, link_body, load_hand
from cybhand_drake.kernels import HandParameters
from cybhand_drake.models import OBJECT_INSTANCE
from cybhand_drake.scalar import elements, sqrt

__all__ = ["ContactGeometry", "Contacts", "GraspKinematics", "HandModel", "quaternion_to_rotation", "tip_spheres"]



@dataclass(frozen=True)
class ContactGeometry:
    """Contact-relevant geometry of the scene, read from the SDF via SceneGraph.

    Attributes:
        hand: the hand's description.
        tip_radius: ρ, radius of every fingertip sphere [m].
        p_TipS: (F, 3) centre of each finger's fingertip sphere in its distal-link frame [m].
        object_shape: "sphere" or "box".
        object_half_size: (3,) half extents of the object (for a sphere, its radius on each axis) [m].
        mu: Coulomb friction coefficient of a fingertip–object pair, combined as Drake does.
        stiffness: point-contact stiffness of a fingertip–object pair, in series [N/m].
    """

    hand: HandDescription
    tip_radius: float
    p_TipS: np.ndarray
    object_shape: str
    object_half_size: np.ndarray
    mu: float
    stiffness: float

    @classmethod
    def from_scene(cls, plant: MultibodyPlant, scene_graph, hand: HandDescription | None = None) -> "ContactGeometry":
        """Read the fingertip spheres and the object's collision shape.

        Args:
            hand: the description of the hand in the plant (default: the default hand).

        Raises:
            ModelError: the hand's links do not form its fingers (:func:`~cybhand_drake.hands.finger_chains`),
                a tip link has no single collision sphere, the fingertips are not
                identical spheres, or the object has no single sphere or box collision geometry.
        """
        hand = hand or load_hand(DEFAULT_HAND)
        inspector = scene_graph.model_inspector()

        def only_geometry(body, what):
            ids = plant.GetCollisionGeometriesForBody(body)
            if len(ids) != 1:
                raise ModelError(f"{what} must have exactly one collision geometry, found {len(ids)}")
            return ids[0]

        tips = tip_spheres(plant, scene_graph, hand)
        radius, _, tip_gid = tips[0]
        if any(abs(r - radius) > 1e-12 for r, _, _ in tips):
            raise ModelError(f"the fingertip spheres of hand {hand.name!r} must have one radius")

        obj_body = object_body(plant)
        if np.linalg.norm(obj_body.default_spatial_inertia().get_com()) > 1e-9:
            raise ModelError("the object's centre of mass must be at its body frame origin")
        obj_gid = only_geometry(obj_body, "the object")
        shape = inspector.GetShape(obj_gid)
        X_OG = inspector.GetPoseInFrame(obj_gid)
        if not X_OG.IsNearlyIdentity(1e-9):
            raise ModelError("the object's collision geometry must sit at its body frame (centre of mass)")
        if isinstance(shape, Sphere):
            kind, half = "sphere", np.full(3, shape.radius())
        elif isinstance(shape, Box):
            kind, half = "box", 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        else:
            raise ModelError(f"object collision shape must be a sphere or a box, got {type(shape).__name__}")

        mu = []
        k = []
        for gid in (tip_gid, obj_gid):
            props = inspector.GetProximityProperties(gid)
            if props is None or not props.HasProperty("material", "coulomb_friction"):
                raise ModelError("fingertips and object need drake:mu_dynamic in drake:proximity_properties")
            mu.append(props.GetProperty("material", "coulomb_friction").dynamic_friction())
            if not props.HasProperty("material", "point_contact_stiffness"):
                raise ModelError("fingertips and object need drake:point_contact_stiffness")
            k.append(props.GetProperty("material", "point_contact_stiffness"))
        return cls(
            hand=hand,
            tip_radius=radius,
            p_TipS=np.array([p for _, p, _ in tips]),
            object_shape=kind,
            object_half_size=half,
            mu=2 * mu[0] * mu[1] / (mu[0] + mu[1]),
            stiffness=k[0] * k[1] / (k[0] + k[1]),
        )

    def surface_point(self, p_OS: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest points of the object surface to points S outside it, and the outward normals.

        Args:
            p_OS: (n, 3) the points in the object frame O [m], any scalar type.

        Returns:
            (p_OC, n_O): (n, 3) surface points and outward unit normals, both in O.
        """
        if self.object_shape == "sphere":
            n = p_OS / np.sqrt((p_OS * p_OS).sum(axis=1))[:, None]
            return self.object_half_size[0] * n, n
        h = self.object_half_size
        p_OC = np.where(p_OS > h, h, np.where(p_OS < -h, -h, p_OS))
        d = p_OS - p_OC
        return p_OC, d / np.sqrt((d * d).sum(axis=1))[:, None]

    def surface_point_towards(self, directions):
        """Where the rays from O along directions leave the object, and the outward normals there.

        Used to place the grasp. Args: directions (m, 3) in O (float), not necessarily unit.

        Returns:
            (p_OC, n_O): (m, 3) surface points [m] and unit outward normals, in O.
        """
        d = np.asarray(directions, float)
        d = d / np.linalg.norm(d, axis=1)[:, None]
        if self.object_shape == "sphere":
            return self.object_half_size[0] * d, d
        ratios = self.object_half_size[None, :] / np.maximum(np.abs(d), 1e-12)
        rows, face = np.arange(len(d)), np.argmin(ratios, axis=1)
        n = np.zeros_like(d)
        n[rows, face] = np.sign(d[rows, face])
        return ratios[rows, face][:, None] * d, n


def _clamp(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


def _prefixed_name(finger: str, joint) -> str:
    return joint.name() if joint.name().startswith(finger) else f"{finger}_{joint.name()}"


def tip_spheres(plant: MultibodyPlant, scene_graph, hand: HandDescription) -> list[tuple]:
    """(radius [m], centre S_i in the distal link (3,) [m], geometry id) of each finger's fingertip sphere.

    The distal link is the child of the finger's last joint; a tip link welded below it
    has its sphere's centre expressed in the distal link.

    Raises:
        ModelError: a tip link's contact geometry cannot be found
            (:func:`~cybhand_drake.hands.contact_geometry`), or it is not a sphere.
    """
    inspector = scene_graph.model_inspector()
    context = plant.CreateDefaultContext()
    tips = []
    for finger, chain in zip(hand.fingers, finger_chains(plant, hand)):
        body = link_body(plant, hand, finger.tip, f"tip link of finger {finger.name!r}")
        gid = contact_geometry(plant, inspector, hand, finger)
        shape = inspector.GetShape(gid)
        if not isinstance(shape, Sphere):
            raise ModelError(f"the contact geometry of finger {finger.name!r} must be a sphere, got {type(shape).__name__}")
        p_TS = inspector.GetPoseInFrame(gid).translation()
        distal = chain[-1].child_body()
        if body.index() != distal.index():  # a tip link welded below the distal link: S in the distal link
            p_TS = plant.CalcRelativeTransform(context, distal.body_frame(), body.body_frame()).multiply(p_TS)
        tips.append((shape.radius(), p_TS, gid))
    return tips


def object_body(plant: MultibodyPlant):
    """The object's single body (the free body of the ``object`` model instance)."""
    bodies = plant.GetBodyIndices(plant.GetModelInstanceByName(OBJECT_INSTANCE))
    if len(bodies) != 1:
        raise ModelError(f"the object model must have exactly one link, found {len(bodies)}")
    return plant.get_body(bodies[0])


def quaternion_to_rotation(q):
    """R_WO of a (w, x, y, z) quaternion, normalised first; any scalar type. Returns (3, 3)."""
    w, x, y, z = elements(q)
    norm = sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass
class Contacts:
    """The fingertip contacts at one configuration, all (F, 3), in W unless noted.

    Attributes:
        p_WC: contact points, on the object surface [m].
        n_W: outward unit normals of the object.
        r: p_WC − p_WO, the lever arms of the grasp map [m].
        p_TipC: contact points in each distal-link frame (the fingertip material point) [m].
        p_WS: fingertip sphere centres [m].
    """

    p_WC: np.ndarray
    n_W: np.ndarray
    r: np.ndarray
    p_TipC: np.ndarray
    p_WS: np.ndarray


@dataclass
class GraspKinematics:
    """Contacts and fingertip Jacobians at one plant state (see :meth:`HandModel.kinematics`).

    Attributes:
        context: the model plant's context, holding that state.
        contacts: the fingertip contacts.
        kappa: κ_i (F, 3, J), the translational Jacobians of the points C_i in W [m/rad].
    """

    context: object
    contacts: Contacts
    kappa: np.ndarray


class HandModel:
    """Indices and kinematics of hand and object on one plant (float or AutoDiffXd).

    The state x = (q, v) of every plant built by :func:`cybhand_drake.models.make_plant`
    or ``make_model_plant`` has the same layout: hand joint angles, then the object's
    quaternion (w, x, y, z) and position p_WO; hand joint rates, then ω_WO, v_WO.
    """

    def __init__(self, plant: MultibodyPlant, geometry: ContactGeometry):
        self.plant = plant
        self.geometry = geometry
        self.world_frame = plant.world_frame()
        #: the hand's description.
        self.description = geometry.hand
        chains = finger_chains(plant, self.description)
        #: the fingers' names, in the order of every stacked vector.
        self.fingers = self.description.finger_names
        #: J_i, each finger's joints.
        self.joint_counts = tuple(len(chain) for chain in chains)
        #: F, the number of fingers; J = max J_i, the joint slots per finger; n = Σ J_i, the hand's joints.
        self.F, self.J = len(chains), max(self.joint_counts)
        self.n = sum(self.joint_counts)
        #: whether every finger has J joints (then slot vectors are joint vectors).
        self.even = self.n == self.F * self.J
        #: (n,) where each joint sits among the F J slots (finger by finger, the padding first).
        self.slots = np.concatenate([self.J * i + np.arange(self.J - count, self.J) for i, count in enumerate(self.joint_counts)])
        #: (F,) slices of each finger's joints in a vector of the hand's n.
        self.finger_joints = [slice(a, a + count) for a, count in zip(np.cumsum((0,) + self.joint_counts[:-1]), self.joint_counts)]
        self.tip_frames = [chain[-1].child_body().body_frame() for chain in chains]
        self.tip_bodies = [f.body() for f in self.tip_frames]
        #: the links that carry the fingertip spheres (the description's tip links: a tip's
        #: distal link, or a link welded below it), whose contacts are the fingers'.
        self.sphere_bodies = [link_body(plant, self.description, f.tip, f"tip link of finger {f.name!r}") for f in self.description.fingers]
        self.joints = [joint for chain in chains for joint in chain]
        #: (n,) velocity indices of the hand joints, finger by finger, palm to tip.
        self.hand_v = np.array([j.velocity_start() for j in self.joints])
        self.hand_q = np.array([j.position_start() for j in self.joints])
        #: each finger's velocity indices (J_i,).
        self.finger_v = [self.hand_v[cols] for cols in self.finger_joints]
        body = object_body(plant)
        self.object_body = body
        self._pose_bodies = [body] + self.tip_bodies
        start = body.floating_positions_start()
        self.object_quaternion_q = np.arange(start, start + 4)
        self.object_position_q = np.arange(start + 4, start + 7)
        vstart = body.floating_velocities_start_in_v()
        self.object_angular_v = np.arange(vstart, vstart + 3)
        self.object_linear_v = np.arange(vstart + 3, vstart + 6)
        self.nq = plant.num_positions()
        self.nv = plant.num_velocities()
        n = self.n
        if self.nq != n + 7:
            ours = {int(joint.index()) for joint in self.joints}
            loose = [plant.get_joint(i).name() for i in plant.GetJointIndices()
                     if plant.get_joint(i).num_velocities() and int(i) not in ours and plant.get_joint(i).child_body().index() != body.index()]  # fmt: skip
            raise ModelError(f"hand {self.description.name!r}: joints {loose} move but belong to no finger (every joint of the hand must lie on a finger's chain)")
        if not (np.array_equal(self.hand_v, np.arange(n)) and np.array_equal(self.hand_q, np.arange(n)) and vstart == n and start == n):
            raise ModelError("unexpected state layout: hand joints must come before the object")
        inertia = body.default_spatial_inertia()
        #: object mass [kg] and rotational inertia about O in O [kg m²], from the SDF.
        self.object_mass = inertia.get_mass()
        self.I_O = inertia.Shift(inertia.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        self.joint_lower = np.array([j.position_lower_limits()[0] for j in self.joints])
        self.joint_upper = np.array([j.position_upper_limits()[0] for j in self.joints])
        self.joint_damping = np.array([j.default_damping() for j in self.joints])
        #: (n,) joint names, each prefixed by its finger: "finger_1_abduction", ….
        self.joint_names = [_prefixed_name(f, j) for f, chain in zip(self.fingers, chains) for j in chain]
        self.gravity = plant.gravity_field().gravity_vector()
        self._converted = {}
        self._context = plant.CreateDefaultContext()
        self._memoise = isinstance(plant, MultibodyPlant)
        self._last = None

    @functools.cached_property
    def parameters(self):
        """The :class:`~cybhand_drake.kernels.HandParameters` of this (float) model, for the compiled kernels."""
        return HandParameters.from_hand(self)

    def converted(self, T) -> "HandModel":
        """This model on a copy of its plant in scalar type T (float: itself)."""
        if T is float:
            return self
        if T not in self._converted:
            self._converted[T] = HandModel(self.plant.ToAutoDiffXd(), self.geometry)
        return self._converted[T]

    # -- state access ------------------------------------------------------------------
    def object_pose(self, x):
        """(quaternion (4,), p_WO (3,)) of a state vector x."""
        return x[self.object_quaternion_q], x[self.object_position_q]

    def object_twist(self, x):
        """u̇ = (v_WO, ω_WO), the object twist in W, of a state vector x. Returns (6,)."""
        v = x[self.nq :]
        return np.concatenate([v[self.object_linear_v], v[self.object_angular_v]])

    # -- joint slots (see the module docstring) ------------------------------------------
    def padded(self, values):
        """(F J, …) of (n, …) values of the hand's joints: zeros in the padding slots (any scalar type)."""
        if self.even:
            return values
        values = np.asarray(values)
        out = np.zeros((self.F * self.J,) + values.shape[1:], dtype=values.dtype)
        out[self.slots] = values
        return out

    def unpadded(self, values):
        """(n, …) of (F J, …) slot values: the hand's joints' (the padding's dropped)."""
        return values if self.even else np.asarray(values)[self.slots]

    def padded_state(self, x):
        """A plant state (nq + nv,) as the compiled kernels read it: each joint vector in its slots."""
        if self.even:
            return x
        n, nq = self.n, self.nq
        return np.concatenate([self.padded(x[:n]), x[n:nq], self.padded(x[nq : nq + n]), x[nq + n :]])

    # -- kinematics ----------------------------------------------------------------------
    def kinematics(self, x) -> GraspKinematics:
        """Contacts and κ_i at plant state x (nq + nv,), on this model's own plant context.

        In float the result for the last state is kept, so callers that need it at the
        same state (the Drake path of mapper and controller, the analyses) share one
        evaluation and with it the plant context's caches (the body poses that the
        inverse dynamics and gravity terms reuse). The returned context holds x until a
        call with another state. (The float systems evaluate through
        :mod:`cybhand_drake.kernels` instead.)
        """
        # The state's bytes are the key: comparing them costs far less than np.array_equal.
        key = x.tobytes() if self._memoise else None
        last = self._last
        if last is not None and last[0] == key:
            return last[1]
        context = self._context
        self.plant.SetPositionsAndVelocities(context, x)
        contacts = self.contacts(context, x)
        result = GraspKinematics(context, contacts, self.finger_jacobians(context, contacts.p_TipC))
        if self._memoise:
            self._last = (key, result)
        return result

    def rolling_twist(self, x: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """u̇ = (v_WO, ω_WO) (6,) that joint rates imply when no contact slips, at plant state x's configuration.

        Each contact's fingertip material point moves with the object, κ_i Θ̇_i =
        v_WO + ω_WO × r_i; this is the least-squares solution over the contacts,
        u̇ = (G Gᵀ)⁻¹ G κ_h Θ̇ (any scalar type).

        Args:
            x: plant state (nq + nv,) (its positions are read).
            rates: (n,) Θ̇_h [rad/s].

        Returns:
            (6,) u̇ = (v_WO [m/s], ω_WO [rad/s]).
        """
        kinematics = self.kinematics(x)
        kappa = kinematics.kappa
        slots = self.padded(rates)
        v_C = np.concatenate([kappa[i] @ slots[self.J * i : self.J * i + self.J] for i in range(self.F)])
        G = grasp_map(kinematics.contacts.r)
        return solve(G @ G.T, G @ v_C)

    def contacts(self, context, x) -> Contacts:
        """Contact points and normals for the configuration in ``context`` (state x)."""
        # One array of the object's and the distal links' poses: fewer small copies.
        poses = np.array([self.plant.EvalBodyPoseInWorld(context, body).GetAsMatrix4() for body in self._pose_bodies])
        R_WO, p_WO = poses[0, :3, :3], poses[0, :3, 3]
        R_WTip, p_WTip = poses[1:, :3, :3], poses[1:, :3, 3]
        p_WS = p_WTip + (R_WTip @ self.geometry.p_TipS[:, :, None])[:, :, 0]
        p_OC, n_O = self.geometry.surface_point((p_WS - p_WO) @ R_WO)
        p_WC = p_WO + p_OC @ R_WO.T
        p_TipC = (R_WTip.transpose(0, 2, 1) @ (p_WC - p_WTip)[:, :, None])[:, :, 0]
        return Contacts(p_WC=p_WC, n_W=n_O @ R_WO.T, r=p_WC - p_WO, p_TipC=p_TipC, p_WS=p_WS)

    def finger_jacobians(self, context: Context, p_TipC: np.ndarray) -> np.ndarray:
        """κ_i, the 3 × J translational Jacobians of the fingertip points C_i, in W.

        Block i maps finger i's joint rates (palm to tip, in its slots: zero columns
        for its padding) to the velocity of its material point at C_i; κ_h is their
        block diagonal.

        Args:
            context: a context of ``plant`` at the configuration.
            p_TipC: (F, 3) the points C_i in each fingertip's frame [m].

        Returns:
            array of shape (F, 3, J) [m/rad].
        """
        blocks = []
        for frame, p, cols in zip(self.tip_frames, p_TipC, self.finger_v):
            J = self.plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, frame, p, self.world_frame, self.world_frame
            )
            block = J[:, cols]
            blocks.append(block if len(cols) == self.J else np.concatenate([np.zeros((3, self.J - len(cols))), block], axis=1))
        return np.array(blocks)

    def jacobian_bias(self, context: Context, p_TipC: np.ndarray) -> np.ndarray:
        """κ̇_h Θ̇_h, the acceleration of each point C_i at zero joint acceleration, in W.

        Args:
            context: a context of ``plant`` at the configuration and velocities.
            p_TipC: (F, 3) the points C_i in each fingertip's frame [m].

        Returns:
            array of shape (F, 3) [m/s²].
        """
        return np.array(
            [
                self.plant.CalcBiasTranslationalAcceleration(
                    context, JacobianWrtVariable.kV, frame, p, self.world_frame, self.world_frame
                )[:, 0]
                for frame, p in zip(self.tip_frames, p_TipC)
            ]
        )
