"""A shipped hand written out as URDF, by Drake's reading of its SDF: the tests' URDF hand.

Every link keeps its inertia and collision spheres (with their Drake proximity
properties), every joint its frame, axis, limits, damping and an actuator, so the URDF
hand is the SDF hand in another format (links named ``finger_1__distal`` for
``finger_1::distal``). Visuals are left out.
"""

from pathlib import Path

import yaml
from pydrake.geometry import Sphere
from pydrake.math import RollPitchYaw
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.config import PlantConfig
from cybhand_drake.hands import load_hand
from cybhand_drake.models import make_plant

PROPERTIES = ("mu_dynamic", "mu_static", "point_contact_stiffness", "hunt_crossley_dissipation", "relaxation_time")


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _origin(X) -> str:
    return f'<origin xyz="{_numbers(X.translation())}" rpy="{_numbers(RollPitchYaw(X.rotation()).vector())}"/>'


def export_urdf(name: str, folder: Path) -> Path:
    """Write shipped hand ``name`` as ``folder/NAME.urdf`` with its hand.yaml; returns the hand.yaml."""
    description = load_hand(name)
    plant, scene_graph = make_plant(PlantConfig(), "sphere", DiagramBuilder(), hand=name)
    inspector = scene_graph.model_inspector()
    prefix = description.name + "::"
    instances = [ModelInstanceIndex(i) for i in range(plant.num_model_instances())
                 if plant.GetModelInstanceName(ModelInstanceIndex(i)) == description.name
                 or plant.GetModelInstanceName(ModelInstanceIndex(i)).startswith(prefix)]  # fmt: skip

    def link_name(body) -> str:
        scoped = plant.GetModelInstanceName(body.model_instance()) + "::" + body.name()
        return scoped[len(prefix):].replace("::", "__")

    def element_name(element) -> str:
        """A joint's or an actuator's name, unique in the one namespace of a URDF: finger_1_distal_flexion."""
        scope = plant.GetModelInstanceName(element.model_instance())[len(prefix):]
        return f"{scope.replace('::', '_')}_{element.name()}" if scope else element.name()

    bodies = [plant.get_body(b) for m in instances for b in plant.GetBodyIndices(m)]
    lines = ['<?xml version="1.0"?>', f'<robot name="{description.name}" xmlns:drake="http://drake.mit.edu">']
    for body in bodies:
        spatial = body.default_spatial_inertia()
        com = spatial.get_com()
        I = spatial.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
        lines.append(f'  <link name="{link_name(body)}">')
        lines.append(f'    <inertial><origin xyz="{_numbers(com)}" rpy="0 0 0"/><mass value="{float(spatial.get_mass())!r}"/>'
                     f'<inertia ixx="{float(I[0, 0])!r}" ixy="{float(I[0, 1])!r}" ixz="{float(I[0, 2])!r}" iyy="{float(I[1, 1])!r}" iyz="{float(I[1, 2])!r}" izz="{float(I[2, 2])!r}"/></inertial>')
        for gid in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(gid)
            assert isinstance(shape, Sphere), "the export writes sphere collisions only"
            props = inspector.GetProximityProperties(gid)
            friction = props.GetProperty("material", "coulomb_friction")
            values = {"mu_dynamic": friction.dynamic_friction(), "mu_static": friction.static_friction(),
                      "point_contact_stiffness": props.GetProperty("material", "point_contact_stiffness"),
                      "hunt_crossley_dissipation": props.GetProperty("material", "hunt_crossley_dissipation"),
                      "relaxation_time": props.GetProperty("material", "relaxation_time")}
            lines.append(f'    <collision name="{inspector.GetName(gid).split("::")[-1]}">{_origin(inspector.GetPoseInFrame(gid))}'
                         f'<geometry><sphere radius="{float(shape.radius())!r}"/></geometry><drake:proximity_properties>'
                         + "".join(f'<drake:{k} value="{float(values[k])!r}"/>' for k in PROPERTIES) + "</drake:proximity_properties></collision>")
        lines.append("  </link>")
    joints = [plant.get_joint(j) for j in plant.GetJointIndices() if plant.get_joint(j).child_body().model_instance() in instances
              and plant.get_joint(j).parent_body().index() != plant.world_body().index()]
    joints.sort(key=lambda j: (j.num_velocities() == 0, j.velocity_start() if j.num_velocities() else 0))
    actuated = {int(plant.get_joint_actuator(a).joint().index()): plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices()}
    for joint in joints:
        assert joint.frame_on_child().GetFixedPoseInBodyFrame().IsNearlyIdentity(1e-12), "URDF puts a joint at its child link's frame"
        kind = joint.type_name()
        head = (f'  <joint name="{element_name(joint)}" type="{"fixed" if kind == "weld" else "revolute"}">'
                f'<parent link="{link_name(joint.parent_body())}"/><child link="{link_name(joint.child_body())}"/>')
        if kind == "weld":
            lines.append(head + _origin(joint.frame_on_parent().GetFixedPoseInBodyFrame().multiply(joint.X_FM())) + "</joint>")
            continue
        actuator = actuated[int(joint.index())]
        lines.append(head + _origin(joint.frame_on_parent().GetFixedPoseInBodyFrame()) + f'<axis xyz="{_numbers(joint.revolute_axis())}"/>'
                     f'<limit lower="{float(joint.position_lower_limits()[0])!r}" upper="{float(joint.position_upper_limits()[0])!r}" '
                     f'effort="{float(actuator.effort_limit())!r}" velocity="100.0"/><dynamics damping="{float(joint.default_damping())!r}"/></joint>')
        lines.append(f'  <transmission name="{element_name(joint)}_transmission"><type>transmission_interface/SimpleTransmission</type>'
                     f'<joint name="{element_name(joint)}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
                     f'<actuator name="{element_name(actuator)}"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>')
    lines.append("</robot>")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.urdf").write_text("\n".join(lines) + "\n")
    data = yaml.safe_load(description.path.read_text())
    data.update(model=f"{name}.urdf", packages={})
    data["fingers"] = [{"name": f["name"], "tip": f["tip"].replace("::", "__")} for f in data["fingers"]]
    data["palm"]["link"] = data["palm"]["link"].replace("::", "__")
    (folder / "hand.yaml").write_text(yaml.safe_dump(data))
    return folder / "hand.yaml"
