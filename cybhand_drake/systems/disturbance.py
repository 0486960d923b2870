"""A disturbance on the object: a force pushed on it for a while, through the plant's applied-force port."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce_
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.errors import ConfigError
from cybhand_drake.scalar import SCALARS, as_scalar, values_of

__all__ = ["ObjectPush", "ObjectPush_"]


@TemplateSystem.define("ObjectPush_", T_list=SCALARS)
def ObjectPush_(T):
    class Impl(LeafSystem_[T]):
        """A constant force f_W on the object's centre of mass for ``start ≤ t < start + duration``, zero otherwise.

        Output port:
            object_push: a list of one ``ExternallyAppliedSpatialForce`` for the plant's
                ``applied_spatial_force`` input (no moment about the centre of mass).

        Args:
            body: the object body of the simulated plant (its index and centre of mass are used).
            f_W: (3,) force on the object, in W [N].
            start: when the push begins [s].
            duration: how long it lasts [s]; ∞: for good.

        Raises:
            ConfigError: f_W is not three finite values, or start or duration is negative.
        """

        def _construct(self, body, f_W, start: float, duration: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            f_W = np.asarray(f_W, float)
            if f_W.shape != (3,) or not np.all(np.isfinite(f_W)):
                raise ConfigError(f"a push needs a finite force of three components [N], got {f_W}")
            if not np.isfinite(start) or np.isnan(duration) or start < 0 or duration < 0:
                raise ConfigError(f"a push needs start ≥ 0 and duration ≥ 0 [s], got {start} and {duration}")
            self._body = body
            self._f_W = f_W
            self._window = (float(start), float(start) + float(duration))
            self.DeclareAbstractOutputPort(
                "object_push",
                lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[T]()]),
                self._calc_push,
                {self.time_ticket()},
            )

        def _construct_copy(self, other, converter=None):
            start, end = other._window
            Impl._construct(self, other._body, other._f_W, start, end - start, converter=converter)

        def force(self, t: float) -> np.ndarray:
            """f_W (3,) at time t [s], in W [N]."""
            start, end = self._window
            return self._f_W if start <= t < end else np.zeros(3)

        def _calc_push(self, context, output):
            push = ExternallyAppliedSpatialForce_[T]()
            push.body_index = self._body.index()
            push.p_BoBq_B = as_scalar(self._body.default_com(), T)
            push.F_Bq_W = SpatialForce_[T](as_scalar(np.zeros(3), T), as_scalar(self.force(values_of(context.get_time())), T))
            output.set_value([push])

    return Impl


ObjectPush = ObjectPush_[None]
