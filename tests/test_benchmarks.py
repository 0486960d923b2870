"""The benchmark code runs end to end at tiny sizes and reports what it promises."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"

#: Keys every bench.json holds (see benchmarks/bench.py).
REQUIRED = [
    "analytic_step_us", "neural_step_us", "neural_torch_step_us", "dls_step_us",
    "controller_step_us_analytic", "controller_step_us_neural",
    "closed_loop_over_plant_only_analytic", "closed_loop_over_plant_only_neural",
    "train_seconds", "peak_rss_mb_simulation",
    "analytic_kernel_us", "neural_kernel_us", "python_floor_over_plant_only",
    "closed_loop_over_replayed_plant_analytic", "closed_loop_over_replayed_plant_neural",
    "closed_loop_python_systems_per_step", "realistic_over_ideal_step",
    "sweep_runs_per_hour_per_worker", "sweep_scaling_efficiency_2_workers", "sweep_overhead_s_per_run",
]  # fmt: skip


@pytest.mark.slow
def test_quick_benchmark_writes_positive_finite_figures(tmp_path):
    # A fresh clone compiles the kernels (numba) in the benchmark's first processes: 6 min
    # from a cold cache on a quiet 2-core machine, more on a busy one.
    subprocess.run([sys.executable, str(BENCHMARKS / "bench.py"), "--quick", "--out", str(tmp_path)], check=True, timeout=1200)
    result = json.loads((tmp_path / "bench.json").read_text())
    for key in REQUIRED:
        assert isinstance(result[key], float) and math.isfinite(result[key]) and result[key] > 0, key
    assert result["environment"]["packages"]["drake"]
    steps = result["details"]["step_costs"]
    # The torch twin is the same network, and the shipped network approximates the vectorised κ_h⁻¹Gᵀ.
    assert steps["numpy_torch_max_difference"] < 1e-9
    assert steps["batched"]["neural_vs_analytic_max_relative_difference"] < 0.05
    # The replayed torques retrace the closed loop, so that baseline does the same contact work.
    assert result["details"]["simulation"]["replay_final_object_offset_m"] < 1e-9
    table = (tmp_path / "bench.md").read_text()
    assert "controller step, neural mapper" in table and "plant zero torque" in table


def test_the_camera_bound_on_the_kinematic_offset_is_its_integral():
    """error_budget's bound (a closed form) against the mean of σ(t)² = 1 / (1/σ₀² + f t / σ_p²) over the scored window, by quadrature."""
    from scipy.integrate import quad

    sys.path.insert(0, str(BENCHMARKS))
    try:
        import error_budget
        from cybhand_drake.diagram import make_hand
        from cybhand_drake.estimation import ERROR_SIZE, MEMORY
        from cybhand_drake.scenarios import resolve_scenario
        from cybhand_drake.systems.object_filter import filter_settings
    finally:
        sys.path.remove(str(BENCHMARKS))
    config = resolve_scenario("realistic")
    hand, grasp = make_hand(config)
    prior = filter_settings(config, hand, grasp).memory[MEMORY["covariance"]].reshape(ERROR_SIZE, ERROR_SIZE)
    t0, t1 = config.simulation.settle_s, config.simulation.duration
    f, sigma = config.sensing.camera_rate_hz, config.sensing.camera_position_noise
    mean = sum(quad(lambda t, s2=s2: 1.0 / (1.0 / s2 + f * t / sigma**2), t0, t1)[0] for s2 in prior.diagonal()[15:18]) / (t1 - t0)
    bound = error_budget.offset_bound(config)
    assert math.isclose(bound, math.sqrt(mean), rel_tol=1e-9), (bound, math.sqrt(mean))
    # Held still for the scored window of the realistic run, the camera alone leaves more than 0.05 mm.
    assert bound > 5e-5


@pytest.mark.parametrize("towards", ["finger", "palm"])
def test_a_finger_pushed_to_its_reach_straightens_towards_a_singular_posture(towards):
    """The singular study's static curve on the three-finger hand: σ_min falls as the object is pushed away from the
    first finger's base (or the palm), to under a tenth of its value at the grasp at the reach (found to 1 µm by halving
    the last step), every step lower."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import singular
    finally:
        sys.path.remove(str(BENCHMARKS))
    curve = singular.static_curve("three_finger", 1e-5, 1e-3, towards)
    sigma = curve["sigma_min_m_per_rad"]
    assert curve["reach_m"] == curve["push_m"][-1] and 5e-3 < curve["reach_m"] < 0.05
    assert all(b < a for a, b in zip(sigma, sigma[1:]))  # straightening all the way
    assert sigma[-1] < 0.1 * sigma[0]
    assert singular._push_for(curve, 0.5 * sigma[0]) < curve["reach_m"]
    assert singular._push_for(curve, 0.0) is None


def test_the_fingertip_grasp_rests_short_of_a_straight_finger_pressing_with_its_pole():
    """Planned 0.1 mm short of its pole height, the first finger's last joint lies next to its lower limit and its
    contact's Jacobian is near singular (σ_min under 4 mm/rad); at the study's rest, half a millimetre short, σ_min is
    larger still, and the finger further from straight. (The runs that push it to the limit reach 1.1 mm/rad.)"""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import singular
        from cybhand_drake.diagram import make_hand
    finally:
        sys.path.remove(str(BENCHMARKS))
    tip = singular.fingertip_grasp("cybhand", 1e-5)
    sigmas = []
    near = tip["pole_height_m"] - 1e-4
    for height in (near, tip["object_position"][2]):
        settings = {"object_position": [*tip["object_position"][:2], height], "contact_elevation": tip["contact_elevation"]}
        model, grasp = make_hand(singular._config("cybhand", 1e-5, grasp=settings))
        context = model.plant.CreateDefaultContext()
        model.plant.SetPositions(context, grasp.q)
        centre = grasp.X_WO.translation()
        points = []
        for i, body in enumerate(model.tip_bodies):  # each contact: from the sphere centre towards the object's centre
            X = model.plant.EvalBodyPoseInWorld(context, body)
            S = X @ model.geometry.p_TipS[i]
            points.append(X.inverse() @ (S + model.geometry.tip_radius * (centre - S) / np.linalg.norm(centre - S)))
        sigmas.append(np.linalg.svd(model.finger_jacobians(context, np.array(points))[0], compute_uv=False)[-1])
        if height == near:
            finger = model.finger_joints[0]
            assert grasp.q_hand[finger][-1] - model.joint_lower[finger][-1] < 0.06, grasp.q_hand[finger]  # (0.1 mm from straight: √ of it)
    assert sigmas[0] < 4e-3 and sigmas[0] < 0.6 * sigmas[1], sigmas


def test_the_odometry_budgets_readings_less_their_noise_are_the_noise_free_encoders():
    """odometry_budget's device against the encoders with no noise: the same readings within an encoder step (each rounds to it), at t = 0 only or at every time."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import odometry_budget
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import ConstantVectorSource

        from cybhand_drake.systems.sensing import Encoders
    finally:
        sys.path.remove(str(BENCHMARKS))
    n, nx, period, sigma, step, seed = 3, 5, 0.003, 0.002, 8.9e-5, 7
    angles, offsets, harmonics = np.array([1, 2, 4]), np.array([0.01, -0.02, 0.005]), np.array([[0.003, 0.4, 0.002, -1.0]] * n)
    builder = DiagramBuilder()
    state = builder.AddSystem(ConstantVectorSource(np.array([0.0, 0.3, -0.7, 0.2, 1.1])))
    noisy, clean = (builder.AddSystem(Encoders(nx, angles, offsets, s, step, period, seed, np.zeros(n), harmonics)) for s in (sigma, 0.0))
    less = {first: builder.AddSystem(odometry_budget._LessNoise(n, sigma, seed, period, first)) for first in (True, False)}
    for encoders in (noisy, clean):
        builder.Connect(state.get_output_port(), encoders.get_input_port())
    for system in less.values():
        builder.Connect(noisy.get_output_port(), system.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    for k in range(4):
        context.SetTime(k * period)
        read = {name: system.get_output_port().Eval(system.GetMyContextFromRoot(context)) for name, system in
                (("noisy", noisy), ("clean", clean), ("first", less[True]), ("every", less[False]))}  # fmt: skip
        assert np.max(np.abs(read["every"] - read["clean"])) <= step + 1e-12
        assert np.max(np.abs(read["noisy"] - read["clean"])) > 10 * step  # (the noise is there to take away)
        if k == 0:
            assert np.max(np.abs(read["first"] - read["clean"])) <= step + 1e-12
        else:
            np.testing.assert_array_equal(read["first"], read["noisy"])
