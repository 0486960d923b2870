"""The hand's and object's parameters the kernels read, from a float plant built from the SDF: :class:`HandParameters`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cybhand_drake.errors import ModelError

__all__ = ["HandParameters"]


@dataclass(frozen=True)
class HandParameters:
    """Kinematic, inertial and contact parameters of hand and object, from a float plant.

    F is the number of fingers, each of J revolute joint slots (a shorter finger's
    padding first: zero axis, zero mass, at its base).

    Attributes:
        X_PF: (F, J, 4, 4) pose of each joint's parent frame F: in W for the first joint
            (the palm is welded to the world), in the previous link's frame after it [m].
        axis: (F, J, 3) joint axes, in F (= in M) [-].
        X_MB: (F, J, 4, 4) pose of each link's body frame in its joint's child frame M [m].
        p_TipS: (F, 3) each finger's fingertip sphere centre in its distal-link frame [m].
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].
        mass: (F, J) link masses [kg].
        com: (F, J, 3) centres of mass in B [m].
        inertia: (F, J, 3, 3) rotational inertias about the centre of mass, in B [kg m²].
        reflected_inertia: (F, J) actuator rotor inertias reflected to the joints [kg m²].
        gravity: (3,) gravity acceleration in W [m/s²].
        object_inertia: (10,) object mass [kg], then its rotational inertia about O in O,
            row-major [kg m²].
    """

    X_PF: np.ndarray
    axis: np.ndarray
    X_MB: np.ndarray
    p_TipS: np.ndarray
    box: bool
    half_size: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    reflected_inertia: np.ndarray
    gravity: np.ndarray
    object_inertia: np.ndarray

    @classmethod
    def from_hand(cls, hand) -> "HandParameters":
        """Read the parameters of a float :class:`~cybhand_drake.hand.HandModel`'s plant.

        Raises:
            ModelError: the plant is not the hand's n joints and one free object, or a finger
                is not a serial chain from a link welded to the world to its distal link.
        """
        F, J, n = hand.F, hand.J, hand.n
        if (hand.nq, hand.nv) != (n + 7, n + 6):
            raise ModelError(f"the kernels need {n} hand joints and one free object, got nq = {hand.nq}, nv = {hand.nv}")
        plant = hand.plant
        context = plant.CreateDefaultContext()
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        reflected = {}
        for index in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(index)
            reflected[int(actuator.joint().index())] = actuator.default_reflected_inertia()
        X_PF, axis, X_MB, mass, com, inertia, rotor = [], [], [], [], [], [], []
        for finger, cols in enumerate(hand.finger_joints):
            joints = hand.joints[cols]
            parent = joints[0].parent_body()
            if int(parent.index()) not in welded:
                raise ModelError(f"finger {finger + 1}'s first joint must hang from a link welded to the world")
            X_WP = plant.EvalBodyPoseInWorld(context, parent)
            for k in range(J - len(joints)):  # the padding slots: fixed at the finger's base
                X_PF.append(X_WP.GetAsMatrix4() if k == 0 else np.eye(4))
                axis.append(np.zeros(3))
                X_MB.append(np.eye(4))
                mass.append(0.0)
                com.append(np.zeros(3))
                inertia.append(np.zeros((3, 3)))
                rotor.append(0.0)
            padded = len(joints) < J
            for j, joint in enumerate(joints):
                if j > 0 and joint.parent_body().index() != joints[j - 1].child_body().index():
                    raise ModelError(f"finger {finger + 1}'s joints must form a serial chain")
                X_P = joint.frame_on_parent().GetFixedPoseInBodyFrame()
                X_PF.append((X_WP @ X_P if j == 0 and not padded else X_P).GetAsMatrix4())
                axis.append(joint.revolute_axis())
                X_MB.append(joint.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4())
                spatial = _welded_inertia(plant, context, joint.child_body())
                mass.append(spatial.get_mass())
                com.append(spatial.get_com())
                inertia.append(spatial.Shift(spatial.get_com()).CalcRotationalInertia().CopyToFullMatrix3())
                rotor.append(reflected.get(int(joint.index()), 0.0))
            if joints[-1].child_body().index() != hand.tip_bodies[finger].index():
                raise ModelError(f"finger {finger + 1}'s last joint must carry its distal link")

        def stack(values, shape):
            return np.ascontiguousarray(np.reshape(values, shape), dtype=float)

        geometry = hand.geometry
        return cls(
            X_PF=stack(X_PF, (F, J, 4, 4)),
            axis=stack(axis, (F, J, 3)),
            X_MB=stack(X_MB, (F, J, 4, 4)),
            p_TipS=stack(geometry.p_TipS, (F, 3)),
            box=geometry.object_shape == "box",
            half_size=stack(geometry.object_half_size, (3,)),
            mass=stack(mass, (F, J)),
            com=stack(com, (F, J, 3)),
            inertia=stack(inertia, (F, J, 3, 3)),
            reflected_inertia=stack(rotor, (F, J)),
            gravity=stack(hand.gravity, (3,)),
            object_inertia=stack(np.r_[hand.object_mass, np.ravel(hand.I_O)], (10,)),
        )

    @property
    def geometric(self) -> tuple:
        """The arguments of :func:`mapper_motion` and :func:`eq11` after the state: X_PF … half_size."""
        return self.X_PF, self.axis, self.X_MB, self.p_TipS, self.box, self.half_size

    @property
    def inertial(self) -> tuple:
        """The arguments of :func:`eq11` after the geometric ones: mass … object_inertia."""
        return self.mass, self.com, self.inertia, self.reflected_inertia, self.gravity, self.object_inertia


def _welded_inertia(plant, context, body):
    """The spatial inertia about ``body``'s origin, in its frame, of it and every link welded to it (a fingertip link below the last joint)."""
    spatial = body.default_spatial_inertia().Shift(np.zeros(3))  # a copy: += below must not change the plant's
    for other in plant.GetBodiesWeldedTo(body):
        if other.index() != body.index():
            X_BK = plant.CalcRelativeTransform(context, body.body_frame(), other.body_frame())
            spatial += other.default_spatial_inertia().ReExpress(X_BK.rotation()).Shift(-X_BK.translation())
    return spatial
