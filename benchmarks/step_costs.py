"""Cost of one control step, mapper by mapper, and of batched inverse Jacobians.

All cases run on the same configurations: the plant states of the paper scenario
(analytic closed loop), logged every 5 ms. Figures are wall times [µs], medians of
repeated timings with their interquartile range.

Per control step (batch 1):

- ``analytic``: what AnalyticMapper does when the state changes: finger kinematics,
  contact geometry, fingertip Jacobians and bias accelerations, and the exact 3×3
  solves of N = κ_h⁻¹Gᵀ and b, in the compiled kernel
  (:func:`cybhand_drake.kernels.mapper_motion`); timed through the system (fix its
  input, evaluate N and b).
- ``analytic_drake``: the same N and b through Drake's kinematics from Python (four
  Jacobians, four bias accelerations, body poses) and the numpy solves: the
  AutoDiffXd-capable path, which the float mapper used before the kernel.
- ``dls``: the compiled mapper with the damped least-squares inverse (σ_min per finger).
- ``neural``: what NeuralMapper does: state features, the network and its
  forward-mode derivative (compiled float64 layers), through the system.
- ``analytic_kernel``, ``neural_kernel``, ``neural_kernel_paper_mlp``: the bare
  computations behind those systems, without the system's ports: the compiled
  kernel from the state vector, and ``Network.joint_map`` from the joint angles,
  rates and object twist (taken from the state before timing), for the shipped bilinear network and for an untrained network of the
  paper's size (18-50-50-12 tanh, same cost as a trained one).
- ``neural_torch``: the same N and b from the same weights in torch (float64,
  ``torch.inference_mode``, batch 1, the forward-mode derivative carried through
  the layers as numpy does it), from the state vector to numpy arrays; ``neural_torch_forward`` is the bare
  forward pass for N alone.
- ``controller_<mapper>``: the whole controller step in the closed-loop diagram:
  a new plant state, then the joint torque (mapper, pose errors, grasp terms,
  M_h, C_h, gravity, Eq. 11).

Batched (``batch`` configurations at once, per sample): the network's N for the
whole batch (numpy ``Network.joint_maps``; torch forward) against one vectorised
solve of κ_h⁻¹Gᵀ over the same configurations given their precomputed Jacobians
and lever arms; the Drake kinematics that precompute them (per sample, not
batched) are timed apart.

    python benchmarks/step_costs.py [--repeats 15] [--batch 4096] [--json bench-results/step_costs.json]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch
from pydrake.systems.analysis import Simulator

from common import per_call_us, save_json
from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop, make_mapper
from cybhand_drake.grasp_math import skew
from cybhand_drake.kernels import mapper_motion
from cybhand_drake.network import Network
from cybhand_drake.learning.training import TorchNetwork
from cybhand_drake.systems.mapper import analytic_joint_motion

__all__ = ["logged_states", "torch_twin", "measure"]

MAPPERS = ("analytic", "dls", "neural")


def logged_states(duration: float) -> tuple[object, np.ndarray, np.ndarray]:
    """The analytic closed loop and its plant states over ``duration`` [s] of the paper scenario.

    Returns:
        (loop, times (n,) [s], states (n, nq + nv)).
    """
    loop = build_closed_loop(ScenarioConfig())
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    Simulator(loop.diagram, context).AdvanceTo(duration)
    log = loop.loggers["state"].FindLog(context)
    return loop, log.sample_times(), log.data().T.copy()


def torch_twin(network: Network) -> TorchNetwork:
    """The network's layers in a float64 TorchNetwork (normalised units)."""
    hidden = [W.shape[0] for W, _ in network.layers[:-1]]
    model = TorchNetwork(network.architecture, network.num_state_features, hidden, network.joints).double()
    with torch.no_grad():
        for linear, (W, c) in zip(model.linears, network.layers):
            linear.weight.copy_(torch.from_numpy(W))
            linear.bias.copy_(torch.from_numpy(c))
    return model.eval()


def _torch_joint_map(model: TorchNetwork, network: Network, hand):
    """x ↦ (N, b) in torch at batch 1, for a bilinear network on joint features."""
    if network.architecture != "bilinear" or network.features != "joint":
        raise ValueError("the torch step is written for the bilinear network on joint features (the shipped one)")
    mean, scale = (torch.from_numpy(v)[None] for v in (network.state_mean, network.state_scale))
    out = torch.from_numpy(network.output_scale[:, None] / network.motion_scale[None])
    q, v = hand.hand_q, hand.nq + hand.hand_v
    twist = np.r_[hand.nq + hand.object_linear_v, hand.nq + hand.object_angular_v]

    def joint_map(x):
        with torch.inference_mode():
            zs = (torch.from_numpy(x[q])[None] - mean) / scale
            zs_dot = torch.from_numpy(x[v])[None] / scale
            g, g_dot = zs, zs_dot
            for i, linear in enumerate(model.linears):
                g, g_dot = linear(g), g_dot @ linear.weight.T
                if i < len(model.linears) - 1:
                    g = torch.tanh(g)
                    g_dot = (1 - g * g) * g_dot
            N = out * g.view(12, 6)
            b = (out * g_dot.view(12, 6)) @ torch.from_numpy(x[twist])
            return N.numpy(), b.numpy()

    def forward(x):
        with torch.inference_mode():
            zs = (torch.from_numpy(x[q])[None] - mean) / scale
            return (out * model.body(zs).view(12, 6)).numpy()

    return joint_map, forward


def paper_sized_network(like: Network, seed: int = 0) -> Network:
    """An untrained 18-50-50-12 tanh MLP on joint features, normalised as ``like`` (for timing only)."""
    rng = np.random.default_rng(seed)
    sizes = (18, 50, 50, 12)
    layers = [(rng.normal(0.0, 1.0 / np.sqrt(a), (b, a)), np.zeros(b)) for a, b in zip(sizes[:-1], sizes[1:])]
    return replace(like, architecture="mlp", layers=layers, output_mean=np.zeros(12), motion_mean=np.zeros(6))


def _mapper_step(mapper, states):
    """Callables that give the mapper a new state and evaluate N and b."""
    context = mapper.CreateDefaultContext()
    port = mapper.GetInputPort("plant_state")
    outputs = [mapper.GetOutputPort("joint_motion")]

    def step(x):
        port.FixValue(context, x)
        for output in outputs:
            output.Eval(context)

    return [lambda x=x: step(x) for x in states]


def _drake_joint_motion(hand, context, x):
    """N and b at x through Drake's kinematics, on a context of the hand's plant."""
    hand.plant.SetPositionsAndVelocities(context, x)
    return analytic_joint_motion(hand, context, x)


def _controller_step(name: str, times, states):
    """Callables that set a closed loop's time and plant state and evaluate the joint torque."""
    loop = build_closed_loop(ScenarioConfig(controller=name))
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    plant_context = loop.plant.GetMyMutableContextFromRoot(context)
    torque = loop.controller.GetOutputPort("joint_torque")
    controller_context = loop.controller.GetMyContextFromRoot(context)

    def step(t, x):
        context.SetTime(t)
        loop.plant.SetPositionsAndVelocities(plant_context, x)
        torque.Eval(controller_context)

    return [lambda t=t, x=x: step(t, x) for t, x in zip(times, states)]


def _batched(loop, network: Network, model: TorchNetwork, states, batch: int, repeats: int) -> dict:
    """Per-sample cost of N over a batch: network (numpy, torch) against a vectorised κ_h⁻¹Gᵀ."""
    hand = loop.hand
    context = hand.plant.CreateDefaultContext()
    configurations = states[np.arange(batch) % len(states)]
    kappa = np.empty((batch, 4, 3, 3))
    r = np.empty((batch, 4, 3))

    def kinematics(k):
        hand.plant.SetPositionsAndVelocities(context, configurations[k])
        contacts = hand.contacts(context, configurations[k])
        kappa[k] = hand.finger_jacobians(context, contacts.p_TipC)
        r[k] = contacts.r

    distinct = min(batch, len(states))
    kinematics_us = per_call_us([lambda k=k: kinematics(k) for k in range(distinct)], repeats, distinct)
    for k in range(batch):
        kinematics(k)
    # Per finger, κ_i⁻¹ [I | −[r_i]×]: 4·batch 3×3 systems with six right-hand sides each.
    identities = np.broadcast_to(np.eye(3), (batch, 4, 3, 3))

    def analytic():
        rhs = np.concatenate([identities, -skew(r.reshape(-1, 3)).reshape(batch, 4, 3, 3)], axis=3)
        return np.linalg.solve(kappa, rhs).reshape(batch, 12, 6)

    s = configurations[:, hand.hand_q]
    zs = torch.from_numpy((s - network.state_mean) / network.state_scale)

    def torch_forward():
        with torch.inference_mode():
            return model.body(zs)

    # The network against the vectorised analytic map: the check that both compute the same thing.
    error = np.abs(network.joint_maps(s) - analytic()).max() / np.abs(analytic()).max()
    return {
        "batch": batch,
        "distinct_configurations": distinct,
        "analytic_solve_us_per_sample": _scaled(per_call_us([analytic], repeats, 1), 1 / batch),
        "analytic_kinematics_us_per_sample": kinematics_us,
        "neural_numpy_us_per_sample": _scaled(per_call_us([lambda: network.joint_maps(s)], repeats, 1), 1 / batch),
        "neural_torch_us_per_sample": _scaled(per_call_us([torch_forward], repeats, 1), 1 / batch),
        "neural_vs_analytic_max_relative_difference": float(error),
    }


def _scaled(summary: dict, factor: float) -> dict:
    return {k: v * factor if k != "repeats" else v for k, v in summary.items()}


def measure(duration: float = 0.5, repeats: int = 15, number: int = 200, batch: int = 4096) -> dict:
    """All step and batch costs (see the module docstring).

    Args:
        duration: simulated time whose logged states are the configurations [s].
        repeats: timings per case; number: calls per timing (batch 1).
        batch: configurations per batched evaluation.

    Returns:
        dict: ``step_us`` case → spread (µs), ``batched`` (µs per sample), the
        configuration count, and the largest difference between the numpy and torch N.
    """
    torch.set_num_threads(1)
    loop, times, states = logged_states(duration)
    hand, config = loop.hand, loop.config
    mappers = {name: make_mapper(name, hand, config, loop.grasp) for name in MAPPERS}
    network = mappers["neural"].network
    model = torch_twin(network)
    torch_map, torch_forward = _torch_joint_map(model, network, hand)
    steps = {name: per_call_us(_mapper_step(mapper, states), repeats, number) for name, mapper in mappers.items()}
    geometric = hand.parameters.geometric
    steps["analytic_kernel"] = per_call_us(
        [lambda x=x: mapper_motion(x, *geometric, 1.0, 0.0, np.zeros(hand.n), np.zeros(2)) for x in states], repeats, number
    )
    # The network's inputs (Θ, Θ̇, u̇) are taken from each state before timing, as the kernel's x is.
    inputs = [(x[hand.hand_q], x[hand.nq + hand.hand_v], hand.object_twist(x)) for x in states]
    for name, net in (("neural_kernel", network), ("neural_kernel_paper_mlp", paper_sized_network(network))):
        steps[name] = per_call_us([lambda a=a, net=net: net.joint_map(*a) for a in inputs], repeats, number)
    drake_context = hand.plant.CreateDefaultContext()
    steps["analytic_drake"] = per_call_us(
        [lambda x=x: _drake_joint_motion(hand, drake_context, x) for x in states], repeats, number
    )
    steps["neural_torch"] = per_call_us([lambda x=x: torch_map(x) for x in states], repeats, number)
    steps["neural_torch_forward"] = per_call_us([lambda x=x: torch_forward(x) for x in states], repeats, number)
    for name in MAPPERS:
        steps[f"controller_{name}"] = per_call_us(_controller_step(name, times, states), repeats, number)
    numpy_motion = mappers["neural"].GetOutputPort("joint_motion")
    context = mappers["neural"].CreateDefaultContext()
    mappers["neural"].GetInputPort("plant_state").FixValue(context, states[-1])
    torch_difference = np.abs(torch_map(states[-1])[0].reshape(-1) - numpy_motion.Eval(context)[:72]).max()
    return {
        "configurations": len(states),
        "step_us": steps,
        "batched": _batched(loop, network, model, states, batch, max(3, repeats // 3)),
        "numpy_torch_max_difference": float(torch_difference),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.5, help="simulated time of the configurations [s]")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--number", type=int, default=200, help="calls per timing")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--json", default="bench-results/step_costs.json")
    args = parser.parse_args()
    result = measure(args.duration, args.repeats, args.number, args.batch)
    save_json(args.json, result)
    for name, s in result["step_us"].items():
        print(f"{name:24s} {s['median']:9.1f} µs  (IQR {s['q1']:.1f}–{s['q3']:.1f})")


if __name__ == "__main__":
    main()
