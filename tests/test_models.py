"""The SDF models against independent oracles, and clear errors for unusable models.

Inertias: each link's SDF mass, centre of mass and rotational inertia are compared
with Drake's ``CalcSpatialInertia`` of the link's visual shapes at uniform density.
The density is the SDF mass over the visual volume, so it is checked against the
density documented in sdf/README.md (which makes the mass check non-trivial).
"""

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import CalcSpatialInertia, RevoluteJoint, SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.config import PlantConfig
from cybhand_drake.errors import ModelError
from cybhand_drake.hand import ContactGeometry
from cybhand_drake.models import OBJECT_INSTANCE, add_scene, make_plant, object_names, resolve_object

#: Relative tolerance of SDF density and rotational inertia against the oracle.
RTOL = 1e-3
#: Tolerance of the SDF centre of mass against the oracle [m].
COM_ATOL = 1e-6
#: Uniform densities documented in sdf/README.md [kg/m³].
HAND_DENSITY = 1500.0
OBJECT_DENSITY = {"sphere": 442.0, "box": 480.0}

#: (scene object, model instance, link, documented density) of every link checked.
#: Model instances of the default hand's fingers.
FINGERS = tuple(f"cybhand::finger_{i}" for i in range(1, 5))
LINKS = (
    [("sphere", "cybhand", "palm", HAND_DENSITY)]
    + [("sphere", finger, link, HAND_DENSITY) for finger in FINGERS for link in ("knuckle", "proximal", "distal")]
    + [(name, OBJECT_INSTANCE, "object", density) for name, density in OBJECT_DENSITY.items()]
)

#: A valid object whose collision shape is a cylinder, which the controller cannot use.
CYLINDER_SDF = """<?xml version="1.0"?>
<sdf version="1.9">
  <model name="cylinder">
    <link name="object">
      <inertial>
        <mass>0.05</mass>
        <inertia>
          <ixx>1.647e-05</ixx><iyy>1.647e-05</iyy><izz>1.96e-05</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
        </inertia>
      </inertial>
      <collision name="collision">
        <geometry><cylinder><radius>0.028</radius><length>0.04</length></cylinder></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic>1.0</drake:mu_dynamic>
          <drake:point_contact_stiffness>1.0e6</drake:point_contact_stiffness>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""


@cache
def scene(object_name: str):
    """(plant, scene_graph) of the simulated scene with one object, built once."""
    return make_plant(PlantConfig(), object_name, DiagramBuilder())


def volume(shape) -> float:
    """Volume of a Sphere, Cylinder or Box [m³]."""
    if isinstance(shape, Sphere):
        return 4.0 / 3.0 * np.pi * shape.radius() ** 3
    if isinstance(shape, Cylinder):
        return np.pi * shape.radius() ** 2 * shape.length()
    if isinstance(shape, Box):
        return shape.width() * shape.depth() * shape.height()
    raise TypeError(f"no volume formula for {type(shape).__name__}")


def rotational_inertia_about_com(M: SpatialInertia) -> np.ndarray:
    """(3, 3) rotational inertia about the centre of mass, in the body frame [kg m²]."""
    return M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()


@pytest.mark.parametrize("shape", [Sphere(0.01), Cylinder(0.007, 0.03), Box(0.16, 0.16, 0.02)], ids=repr)
def test_volume_is_drakes_unit_density_mass(shape):
    assert volume(shape) == pytest.approx(CalcSpatialInertia(shape, 1.0).get_mass(), rel=1e-12)


@pytest.mark.parametrize("object_name, instance, link, documented_density", LINKS)
def test_link_inertia_is_that_of_its_visual_shapes(object_name, instance, link, documented_density):
    plant, scene_graph = scene(object_name)
    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName(link, plant.GetModelInstanceByName(instance))
    geometries = plant.GetVisualGeometriesForBody(body)
    assert geometries, f"{instance}::{link} has no visual geometry"
    M_sdf = body.default_spatial_inertia()
    density = M_sdf.get_mass() / sum(volume(inspector.GetShape(g)) for g in geometries)
    assert density == pytest.approx(documented_density, rel=RTOL)

    M_oracle = SpatialInertia.Zero()
    for g in geometries:
        X_BG = inspector.GetPoseInFrame(g)
        M_GGo_G = CalcSpatialInertia(inspector.GetShape(g), density)
        M_oracle += M_GGo_G.ReExpress(X_BG.rotation()).Shift(-X_BG.translation())

    assert M_sdf.get_mass() == pytest.approx(M_oracle.get_mass(), rel=RTOL)
    np.testing.assert_allclose(M_sdf.get_com(), M_oracle.get_com(), rtol=0, atol=COM_ATOL)
    I_oracle = rotational_inertia_about_com(M_oracle)
    np.testing.assert_allclose(
        rotational_inertia_about_com(M_sdf), I_oracle, rtol=RTOL, atol=1e-9 * np.abs(I_oracle).max()
    )


def test_hand_has_twelve_actuated_revolute_joints():
    plant, _ = scene("sphere")
    assert plant.num_actuators() == 12
    for finger in FINGERS:
        instance = plant.GetModelInstanceByName(finger)
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
        assert len(joints) == 3 and all(isinstance(j, RevoluteJoint) for j in joints), finger
        actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices(instance)]
        assert sorted(a.joint().index() for a in actuators) == sorted(j.index() for j in joints), finger
        for actuator in actuators:
            assert 0 < actuator.effort_limit() < np.inf, actuator.name()
        for joint in joints:
            lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
            assert np.isfinite(lower) and np.isfinite(upper) and lower < upper, f"{finger} {joint.name()}"


def test_shipped_objects_include_sphere_and_box():
    names = object_names()
    assert {"sphere", "box"} <= set(names)
    assert all(Path(resolve_object(name)).is_file() for name in names)


def test_unknown_object_name_is_a_model_error():
    with pytest.raises(ModelError, match="unknown object"):
        resolve_object("no_such_object")


def test_missing_object_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        resolve_object(str(tmp_path / "missing.sdf"))


def test_malformed_object_file_is_a_model_error(tmp_path):
    path = tmp_path / "truncated.sdf"
    text = Path(resolve_object("sphere")).read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(ModelError, match="cannot load the hand 'cybhand' with object"):
        add_scene(MultibodyPlant(0.0), str(path))


def test_cylinder_object_is_rejected_by_contact_geometry(tmp_path):
    path = tmp_path / "cylinder.sdf"
    path.write_text(CYLINDER_SDF)
    plant, scene_graph = make_plant(PlantConfig(), str(path), DiagramBuilder())
    with pytest.raises(ModelError, match="sphere or a box"):
        ContactGeometry.from_scene(plant, scene_graph)
