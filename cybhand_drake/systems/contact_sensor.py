"""Fingertip force sensing from the plant's contact results, for the logs and the drop check.

The controller measures the fingertip forces from the joint torques the contacts cause
(:mod:`cybhand_drake.systems.controller`); this sensor reads the true forces from the
contact results, one binding call per contact, and is evaluated only when a logger or
the drop check asks (both ports share one reading of the results).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults_
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.hand import HandModel
from cybhand_drake.systems._scalar import SCALARS, as_scalar, elements, sqrt, values_of

__all__ = ["FingertipForceSensor", "FingertipForceSensor_"]


def _normal_BA_W(pair) -> np.ndarray:
    """Float unit normal from geometry B into A of a point pair, in W.

    pydrake cannot hand out ``nhat_BA_W`` of an AutoDiffXd pair (it is bound by
    reference), so that case rebuilds it from the witness points, which are copied:
    p_WCb − p_WCa = depth · nhat_BA_W.
    """
    if isinstance(pair.depth, float):
        return np.asarray(pair.nhat_BA_W, float)
    d = np.array([a.value() - b.value() for a, b in zip(pair.p_WCb, pair.p_WCa)])
    return d / np.linalg.norm(d)


@TemplateSystem.define("FingertipForceSensor_", T_list=SCALARS)
def FingertipForceSensor_(T):
    class Impl(LeafSystem_[T]):
        """Per-finger contact forces on the object, as a six-axis fingertip sensor would give.

        Input port:
            contact_results: the plant's ``ContactResults``.
        Output ports:
            fingertip_forces: (12,) force each fingertip applies to the object, in W [N]
                (zero for a finger out of contact).
            contact_force_components: (12,) pressing (normal) force of fingers 1–4, then
                the magnitude of their tangential (friction) force [N], then the slip
                speed of their contact points [m/s] (Drake's, zero out of contact).
        """

        def _construct(self, hand: HandModel, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._hand = hand
            # (body A, body B) as plain ints → (finger, sign): comparing and hashing BodyIndex
            # objects costs more than the forces.
            obj = int(hand.object_body.index())
            self._pairs = {}
            for i, body in enumerate(hand.tip_bodies):
                self._pairs[(int(body.index()), obj)] = (i, 1.0)
                self._pairs[(obj, int(body.index()))] = (i, -1.0)
            self._results_port = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults_[T]()))
            self._reading = self.DeclareCacheEntry(
                "finger_forces",
                ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_reading),
                {self._results_port.ticket()},
            )
            self.DeclareVectorOutputPort("fingertip_forces", 12, self._calc_forces, {self._reading.ticket()})
            self.DeclareVectorOutputPort("contact_force_components", 12, self._calc_components, {self._reading.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._hand, converter=converter)

        def finger_forces(self, context):
            """(forces (4, 3), outward object normals (4, 3), slip speeds (4,) [m/s]) of the current contacts.

            contact_force() acts on body B and nhat_BA_W points from B into A; the sign
            of the pair turns both into the force on the object and its outward normal.
            """
            results = self._results_port.Eval(context)
            pairs = self._pairs
            # Python scalars: element arithmetic on them costs a fraction of numpy's.
            forces = [0.0] * 12
            normals = np.zeros((4, 3))
            slip = [0.0] * 4
            for k in range(results.num_point_pair_contacts()):
                info = results.point_pair_contact_info(k)
                hit = pairs.get((int(info.bodyA_index()), int(info.bodyB_index())))
                if hit is None:
                    continue
                i, sign = hit
                fx, fy, fz = info.contact_force().tolist()
                forces[3 * i] += sign * fx
                forces[3 * i + 1] += sign * fy
                forces[3 * i + 2] += sign * fz
                normals[i] = sign * _normal_BA_W(info.point_pair())
                slip[i] = info.slip_speed()
            return as_scalar(forces, T).reshape(4, 3), normals, slip

        def _calc_reading(self, context, value):
            value.set_value(self.finger_forces(context))

        def _calc_forces(self, context, output: BasicVector_[T]):
            output.SetFromVector(self._reading.Eval(context)[0].reshape(12))

        def _calc_components(self, context, output: BasicVector_[T]):
            forces, normals, slip = self._reading.Eval(context)
            pressing, magnitude = [], []
            # Finger by finger on Python scalars: f_n = −f·n, f_t = f + f_n n.
            for f, n in zip(forces, normals):
                fx, fy, fz = elements(f)
                nx, ny, nz = elements(n)
                p = -(fx * nx + fy * ny + fz * nz)
                tx, ty, tz = fx + p * nx, fy + p * ny, fz + p * nz
                pressing.append(p)
                magnitude.append(sqrt(tx * tx + ty * ty + tz * tz) if p != 0 else 0 * p)
            output.SetFromVector(as_scalar(np.array(pressing + magnitude + [values_of(s) for s in slip]), T))

    return Impl


FingertipForceSensor = FingertipForceSensor_[None]
