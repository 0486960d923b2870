"""The numerical watchdog: a NaN in the loop or a failing step stops the run, keeps the logs, and no NaN reaches the metrics."""

import json

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

from cybhand_drake.config import ScenarioConfig, SimulationConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.metrics import compute_metrics
from cybhand_drake.simulation import first_nonfinite_signal, simulate, write_results

#: When the injected fault starts [s].
FAULT_TIME = 0.1


class GeneralizedForceFault(LeafSystem):
    """Zero generalized force (nv,) until FAULT_TIME, then NaN, or (``raises``) a RuntimeError."""

    def __init__(self, nv: int, raises: bool = False):
        super().__init__()
        self._raises = raises
        self.DeclareVectorOutputPort("generalized_force", nv, self._calc)

    def _calc(self, context, output):
        if context.get_time() < FAULT_TIME:
            output.SetFromVector(np.zeros(output.size()))
        elif self._raises:
            raise RuntimeError("injected failure\nsecond line")
        else:
            output.SetFromVector(np.full(output.size(), np.nan))


class NaNMapper(LeafSystem):
    """A mapper whose N turns NaN at FAULT_TIME (a broken network, say); zero N and bias before."""

    def __init__(self, nx: int):
        super().__init__()
        self.DeclareVectorInputPort("plant_state", nx)
        self.DeclareVectorOutputPort("joint_motion", 84, self._calc_motion)

    def _calc_motion(self, context, output):
        # From the check at FAULT_TIME on (check times add up to a hair below it), so the watchdog, not the plant, sees it first.
        bad = np.nan if context.get_time() > FAULT_TIME - 1e-9 else 0.0
        output.SetFromVector(np.r_[np.full(72, bad), np.zeros(12)])


def _loop_with_fault(raises: bool):
    loop = build_closed_loop(ScenarioConfig(simulation=SimulationConfig(duration=0.6)), build=False)
    fault = loop.builder.AddNamedSystem("fault", GeneralizedForceFault(loop.plant.num_velocities(), raises))
    loop.builder.Connect(fault.get_output_port(), loop.plant.get_applied_generalized_force_input_port())
    return loop.build()


def _strict_json(text):
    def refuse(constant):
        raise AssertionError(f"metrics.json holds {constant}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("raises", [False, True], ids=["nan_force", "step_raises"])
def test_a_fault_stops_the_run_and_writes_strict_metrics(tmp_path, raises):
    loop = _loop_with_fault(raises)
    result = simulate(loop)
    assert result.status == "simulation_failed"
    assert len(result.message.splitlines()) == 1 and result.message.startswith("at t = 0.1")
    # Drake refuses a NaN on a plant input itself, at the step it arrives.
    needle = "the simulator failed: " + ("injected failure" if raises else "Detected NaN in applied generalized force")
    assert needle in result.message, result.message
    t = result.logs["t [s]"].to_numpy()
    assert len(t) > 10 and FAULT_TIME - 0.01 <= t[-1] <= FAULT_TIME + 0.011
    metrics = _strict_json((write_results(result, loop, tmp_path) / "metrics.json").read_text())
    assert metrics["status"] == "simulation_failed" and metrics["message"] == result.message
    assert metrics["sim_time_s"] == pytest.approx(t[-1])
    assert metrics["rms_position_error_m"] is None and "ended before settle_s = 0.5 s" in metrics["null_reason"]


def test_the_watchdog_stops_a_run_whose_torque_turns_nan(tmp_path):
    config = ScenarioConfig(simulation=SimulationConfig(duration=0.5, settle_s=0.05))
    nx = build_closed_loop(config, build=False).plant.num_multibody_states()
    loop = build_closed_loop(config, mapper=NaNMapper(nx))
    result = simulate(loop)
    assert result.status == "simulation_failed"
    assert result.message == "at t = 0.100 s the joint torque tau_finger_1_abduction is nan", result.message
    assert result.logs["t [s]"].iloc[-1] == pytest.approx(FAULT_TIME - config.simulation.log_period)  # the last sample before
    metrics = _strict_json((write_results(result, loop, tmp_path) / "metrics.json").read_text())
    assert metrics["status"] == "simulation_failed" and 0 < metrics["rms_position_error_m"] < 1e-3


def test_the_watchdog_names_the_first_nonfinite_signal(loop):
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    assert first_nonfinite_signal(loop, context) is None
    x = loop.initial_state()
    x[loop.plant.num_positions() + 2] = np.inf
    loop.plant.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector(x)  # the plant's setters refuse inf
    found = first_nonfinite_signal(loop, context)
    assert found == f"the plant state {loop.plant.GetStateNames(True)[loop.plant.num_positions() + 2]} is inf"


def test_nan_in_the_logs_becomes_null_metrics_with_a_reason(loop):
    logs = simulate(loop, duration=0.6).logs
    logs.loc[logs["t [s]"] >= 0.55, ["position_error [m]", "tau_finger_2_distal_flexion [N*m]"]] = np.nan
    metrics = compute_metrics(logs, loop, wall_time=1.0, status="simulation_failed")
    assert metrics["rms_position_error_m"] is None and metrics["max_joint_torque_Nm"] is None
    assert metrics["rms_orientation_error_rad"] > 0 and metrics["min_active_contacts"] == 4
    assert metrics["null_reason"] == (
        "rms_position_error_m, max_position_error_m, max_joint_torque_Nm: not finite, "
        "the logs hold NaN or infinite values from t = 0.550 s"
    )
    json.dumps(metrics, allow_nan=False)
