"""The object push: its force, where the plant takes it, and what it does to the held object."""

import numpy as np
import pytest

from cybhand_drake.config import ScenarioConfig, TrajectoryConfig
from cybhand_drake.diagram import add_object_push, build_closed_loop
from cybhand_drake.errors import ConfigError
from cybhand_drake.simulation import simulate
from cybhand_drake.systems.disturbance import ObjectPush

STILL = ScenarioConfig(trajectory=TrajectoryConfig(amplitude=(0.0,) * 6))
PUSH_W = np.array([0.0, 0.3, 0.0])  # [N]


def _pushed_loop(start=0.1, duration=0.2):
    loop = build_closed_loop(STILL, build=False)
    push = add_object_push(loop, PUSH_W, start, duration)
    return loop.build(), push


def test_push_reaches_the_plant_on_the_object_com_only_inside_its_window():
    loop, push = _pushed_loop()
    body = loop.plant.get_body(loop.hand.object_body.index())
    context = loop.diagram.CreateDefaultContext()
    plant_context = loop.plant.GetMyContextFromRoot(context)
    port = loop.plant.get_applied_spatial_force_input_port()
    for t, expected in [(0.05, np.zeros(3)), (0.1, PUSH_W), (0.25, PUSH_W), (0.31, np.zeros(3))]:
        context.SetTime(t)
        (force,) = port.Eval(plant_context)
        assert force.body_index == body.index()
        np.testing.assert_allclose(force.p_BoBq_B, body.default_com(), atol=1e-15)
        np.testing.assert_allclose(force.F_Bq_W.translational(), expected, atol=1e-15)
        np.testing.assert_allclose(force.F_Bq_W.rotational(), np.zeros(3), atol=1e-15)
    assert push.ToAutoDiffXd().force(0.2) @ PUSH_W == pytest.approx(PUSH_W @ PUSH_W, rel=1e-12)


def test_a_push_displaces_the_held_object_along_the_force_and_the_loop_pulls_it_back():
    loop, _ = _pushed_loop(start=0.1, duration=0.2)
    result = simulate(loop, duration=0.8)
    assert result.status == "ok" and result.metrics["min_active_contacts"] == 4
    logs = result.logs.set_index("t [s]")
    dy = -logs["position_error_y [m]"]  # p_WO_y − p_WO_y_desired [m]
    assert abs(dy.loc[:0.095]).max() < 5e-6  # nothing before the push
    assert dy.loc[0.1:0.3].max() > 5e-5  # a 0.3 N push moves the 50 g sphere tens of µm along +y
    assert dy.loc[0.1:0.3].max() > 20 * max(abs(logs.loc[0.1:0.3, f"position_error_{a} [m]"]).max() for a in "xz")
    assert abs(dy.iloc[-1]) < 0.5 * dy.max()  # and it is coming back


def test_a_push_needs_an_unbuilt_loop_and_a_well_formed_force():
    with pytest.raises(ConfigError, match="already built"):
        add_object_push(build_closed_loop(STILL), PUSH_W, 0.1, 0.2)
    loop = build_closed_loop(STILL, build=False)
    body = loop.plant.get_body(loop.hand.object_body.index())
    for f_W, start, duration in [((0.0, 1.0), 0.0, 1.0), ((np.nan, 0.0, 0.0), 0.0, 1.0), (PUSH_W, -1.0, 1.0), (PUSH_W, 0.0, -0.1)]:
        with pytest.raises(ConfigError):
            ObjectPush(body, f_W, start, duration)
