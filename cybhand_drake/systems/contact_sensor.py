"""Fingertip forces from the plant's contact results, for the logs and the drop check.

The controller measures the fingertip forces from the joint torques the contacts cause
(:mod:`cybhand_drake.systems.controller`); what is here reads the true forces from the
contact results, one binding call per contact:

- :class:`FingertipForceSensor` gives them on vector ports, for the drop check and
  scripts (both ports share one reading of the results);
- :class:`ContactLog` keeps a copy of the contact results at every log period and reads
  them only when the log is asked for, after the run: reading them while the simulation
  runs would cost a Python pass over the contacts at every sample.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults_
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.hand import HandModel
from cybhand_drake.scalar import SCALARS, as_scalar, elements, sqrt, values_of

__all__ = ["ContactLog", "ContactLog_", "ContactReadings", "FingertipForceSensor", "FingertipForceSensor_", "reading_size"]


def reading_size(fingers: int) -> int:
    """Size of one reading of F fingers: the fingertip forces (3F), then their components (3F), see FingertipForceSensor."""
    return 6 * fingers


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


def fingertip_pairs(hand: HandModel) -> dict:
    """(body A index, body B index) as plain ints → (finger, sign) for every fingertip–object pair.

    Comparing and hashing BodyIndex objects costs more than the forces, hence the ints.
    """
    obj = int(hand.object_body.index())
    pairs = {}
    for i, body in enumerate(hand.sphere_bodies):
        pairs[(int(body.index()), obj)] = (i, 1.0)
        pairs[(obj, int(body.index()))] = (i, -1.0)
    return pairs


def read_contacts(results, pairs: dict, T=float):
    """(forces (F, 3), outward object normals (F, 3), slip speeds (F,) [m/s]) of the fingertip contacts in ``results``.

    contact_force() acts on body B and nhat_BA_W points from B into A; the sign of the
    pair turns both into the force on the object and its outward normal. A finger out
    of contact reads zero. Forces in scalar type T, normals and slip speeds in float.
    """
    # Python scalars: element arithmetic on them costs a fraction of numpy's.
    F = len(pairs) // 2
    forces = [0.0] * (3 * F)
    normals = np.zeros((F, 3))
    slip = [0.0] * F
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
    return as_scalar(forces, T).reshape(F, 3), normals, slip


def force_components(forces, normals, slip) -> list:
    """Pressing (normal) force of each finger, then the magnitude of their tangential force [N], then their slip speeds [m/s].

    Finger by finger on Python scalars (float or AutoDiffXd): f_n = −f·n, f_t = f + f_n n.
    """
    pressing, magnitude = [], []
    for f, n in zip(forces, normals):
        fx, fy, fz = elements(f)
        nx, ny, nz = elements(n)
        p = -(fx * nx + fy * ny + fz * nz)
        tx, ty, tz = fx + p * nx, fy + p * ny, fz + p * nz
        pressing.append(p)
        magnitude.append(sqrt(tx * tx + ty * ty + tz * tz) if p != 0 else 0 * p)
    return pressing + magnitude + [values_of(s) for s in slip]


@TemplateSystem.define("FingertipForceSensor_", T_list=SCALARS)
def FingertipForceSensor_(T):
    class Impl(LeafSystem_[T]):
        """Per-finger contact forces on the object, as a six-axis fingertip sensor would give.

        Input port:
            contact_results: the plant's ``ContactResults``.
        Output ports:
            fingertip_forces: (3F,) force each fingertip applies to the object, in W [N]
                (zero for a finger out of contact).
            contact_force_components: (3F,) pressing (normal) force of each finger, then
                the magnitude of their tangential (friction) force [N], then the slip
                speed of their contact points [m/s] (Drake's, zero out of contact).
        """

        def _construct(self, hand: HandModel, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._hand = hand
            self._pairs = fingertip_pairs(hand)
            self._results_port = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults_[T]()))
            self._reading = self.DeclareCacheEntry(
                "finger_forces",
                ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_reading),
                {self._results_port.ticket()},
            )
            self.DeclareVectorOutputPort("fingertip_forces", 3 * hand.F, self._calc_forces, {self._reading.ticket()})
            self.DeclareVectorOutputPort("contact_force_components", 3 * hand.F, self._calc_components, {self._reading.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._hand, converter=converter)

        def finger_forces(self, context):
            """(forces (F, 3), outward object normals (F, 3), slip speeds (F,) [m/s]) of the current contacts (see :func:`read_contacts`)."""
            return read_contacts(self._results_port.Eval(context), self._pairs, T)

        def _calc_reading(self, context, value):
            value.set_value(self.finger_forces(context))

        def _calc_forces(self, context, output: BasicVector_[T]):
            output.SetFromVector(self._reading.Eval(context)[0].reshape(-1))

        def _calc_components(self, context, output: BasicVector_[T]):
            output.SetFromVector(as_scalar(np.array(force_components(*self._reading.Eval(context))), T))

    return Impl


FingertipForceSensor = FingertipForceSensor_[None]


class ContactReadings:
    """The fingertip readings of a :class:`ContactLog`, with a VectorLog's reading methods.

    ``data()`` is (6F, n): the fingertip forces (3F) then their components (3F), as
    FingertipForceSensor's two ports give them, one column per sample.
    """

    def __init__(self, times: list, results: list, pairs: dict):
        self._times = np.asarray(times, float)
        self._results = results
        self._pairs = pairs
        self._data = None

    def num_samples(self) -> int:
        return len(self._times)

    def sample_times(self) -> np.ndarray:
        return self._times

    def data(self) -> np.ndarray:
        if self._data is None:
            F = len(self._pairs) // 2
            self._data = np.zeros((reading_size(F), len(self._results)))
            for k, results in enumerate(self._results):
                forces, normals, slip = read_contacts(results, self._pairs)
                self._data[: 3 * F, k] = forces.reshape(-1)
                self._data[3 * F :, k] = force_components(forces, normals, slip)
        return self._data


@TemplateSystem.define("ContactLog_", T_list=SCALARS)
def ContactLog_(T):
    class Impl(LeafSystem_[T]):
        """A log of the plant's contact results every ``period`` seconds, read after the run.

        At each sample it keeps a copy of the results (a C++ copy: no pass over the
        contacts while the simulation runs); :meth:`FindLog` reads the fingertip forces
        out of them. The samples fall where a ``LogVectorOutput`` of the same period
        puts its own, from t = 0. Like a VectorLogSink the log lives in the context, so
        every context has its own. Only the float system records (a linearisation's
        AutoDiffXd copy keeps no log).

        Args:
            hand: the HandModel whose fingertips are read.
            period: sampling period [s].

        Input port: ``contact_results``, the plant's ``ContactResults``.
        """

        def _construct(self, hand: HandModel, period: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._hand, self._period = hand, period
            self._pairs = fingertip_pairs(hand)
            self._results_port = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults_[T]()))
            self._log = self.DeclareCacheEntry(
                "log",
                ValueProducer(allocate=lambda: AbstractValue.Make(([], [])), calc=lambda context, value: None),
                {self.nothing_ticket()},
            )
            if T is float:
                self.DeclarePeriodicPublishEvent(period, 0.0, self._record)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._hand, other._period, converter=converter)

        def _records(self, context) -> tuple[list, list]:
            return self._log.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()

        def _record(self, context):
            results = copy.copy(self._results_port.Eval(context))  # first: it may raise (a failing step)
            times, kept = self._records(context)
            times.append(context.get_time())
            kept.append(results)

        def FindLog(self, root_context) -> ContactReadings:
            """The readings recorded so far in the diagram context ``root_context``."""
            times, results = self._records(self.GetMyContextFromRoot(root_context))
            return ContactReadings(list(times), list(results), self._pairs)

        def Clear(self, root_context) -> None:
            """Drop the readings recorded so far (a streamed run's logs, once written)."""
            times, results = self._records(self.GetMyContextFromRoot(root_context))
            times.clear()
            results.clear()

    return Impl


ContactLog = ContactLog_[None]
