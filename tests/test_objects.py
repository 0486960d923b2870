"""Objects given as values (``sphere:DIAMETER[:MASS]``, ``box:X,Y,Z[:MASS]``): their models against closed forms, bad values, a grasp."""

import subprocess
import sys

import numpy as np
import pytest
from pydrake.geometry import Box, SceneGraph, Sphere
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.config import GraspConfig, ScenarioConfig, SimulationConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ModelError
from cybhand_drake.models import resolve_object
from cybhand_drake.simulation import simulate


def parsed(path: str):
    """(spatial inertia about the body origin, collision shape) of the one-link object model in PATH."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    scene_graph = builder.AddSystem(SceneGraph())
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    Parser(plant).AddModels(path)
    plant.Finalize()
    body = plant.GetBodyByName("object")
    (gid,) = plant.GetCollisionGeometriesForBody(body)
    return body.default_spatial_inertia(), scene_graph.model_inspector().GetShape(gid)


def same_inertia(a: SpatialInertia, b: SpatialInertia, rtol=1e-12) -> bool:
    return np.allclose(a.CopyToFullMatrix6(), b.CopyToFullMatrix6(), rtol=rtol, atol=1e-15)


def test_a_value_of_the_shipped_sizes_is_the_shipped_object():
    for value, name in (("sphere:0.06", "sphere"), ("box:0.05,0.05,0.05", "box")):
        (made, made_shape), (shipped, shipped_shape) = parsed(resolve_object(value)), parsed(resolve_object(name))
        assert same_inertia(made, shipped), value
        assert type(made_shape) is type(shipped_shape)


def test_sizes_and_mass_give_the_uniform_solids_inertia():
    inertia, shape = parsed(resolve_object("box:0.04,0.05,0.06:0.1"))
    assert isinstance(shape, Box) and (shape.width(), shape.depth(), shape.height()) == (0.04, 0.05, 0.06)
    assert same_inertia(inertia, SpatialInertia.SolidBoxWithMass(0.1, 0.04, 0.05, 0.06))
    inertia, shape = parsed(resolve_object("sphere:0.045:0.03"))
    assert isinstance(shape, Sphere) and shape.radius() == 0.0225
    assert same_inertia(inertia, SpatialInertia.SolidSphereWithMass(0.03, 0.0225))


def test_without_a_mass_the_shipped_objects_density_is_kept():
    inertia, _ = parsed(resolve_object("sphere:0.045"))
    assert inertia.get_mass() == pytest.approx(0.05 * (0.0225 / 0.03) ** 3, rel=1e-12)  # the shipped sphere: r 30 mm, 50 g
    inertia, _ = parsed(resolve_object("box:0.1,0.05,0.025"))
    assert inertia.get_mass() == pytest.approx(0.06 * (0.1 * 0.05 * 0.025) / 0.05**3, rel=1e-12)  # the shipped cube: 50 mm, 60 g


def test_the_same_value_gives_the_same_file():
    assert resolve_object("sphere:0.045") == resolve_object("sphere:0.045")
    assert resolve_object("sphere:0.045") != resolve_object("sphere:0.046")


@pytest.mark.parametrize(
    "value, says",
    [
        ("sphere:", "must be numbers"),
        ("sphere:abc", "must be numbers"),
        ("sphere:-0.04", "positive"),
        ("sphere:nan", "positive"),
        ("sphere:2", "at most 1 m"),
        ("sphere:0.04,0.05", "takes 1 size"),
        ("box:0.05", "takes 3 size"),
        ("sphere:0.04:0", "mass must be positive"),
        ("sphere:0.04:0.1:2", "takes 1 size"),
        ("cone:0.1", "unknown object"),
    ],
)
def test_bad_values_are_refused_in_one_line(value, says):
    with pytest.raises(ModelError, match=says) as err:
        resolve_object(value)
    assert "\n" not in str(err.value)


def test_the_command_line_refuses_a_bad_value_in_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "cybhand_drake.cli", "simulate", "--object", "box:0.05,0.05", "--out",
                             str(tmp_path / "run")], capture_output=True, text=True)  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.startswith("cybhand: error: ") and result.stderr.count("\n") == 1 and "takes 3 size" in result.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_a_45_mm_sphere_given_as_a_value_is_held_on_the_paper_trajectory():
    config = ScenarioConfig(grasp=GraspConfig(object="sphere:0.045"), simulation=SimulationConfig(duration=2.0))
    result = simulate(build_closed_loop(config))
    m = result.metrics
    assert result.status == "ok" and m["min_active_contacts"] == 4
    # Measured 0.421 µm RMS, 1.03 µm max after 0.5 s (the 60 mm sphere: 0.369 µm over the same 2 s).
    assert m["rms_position_error_m"] < 0.5e-6 and m["max_position_error_m"] < 1.2e-6
