"""Hands as their makers ship them: the Allegro hand's own SDF and URDF unchanged, a hand in MuJoCo's MJCF, and
the description's contact choices and their one-line refusals.

Oracles: the maker's files byte for byte (their git blob ids, recorded in sdf/README.md, against the upstream
commit's); the nonlinear simulation (every fingertip in contact, the error of the shipped copy); Drake's own scene
graph (which geometry collides with which, the meshes a viewer opens).
"""

import hashlib
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.geometry import GeometrySet, Mesh, Role
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.cli import main
from cybhand_drake.config import PlantConfig, ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ModelError
from cybhand_drake.hands import contact_geometry, hand_path, load_hand
from cybhand_drake.models import make_plant
from cybhand_drake.simulation import simulate

ALLEGRO = hand_path("allegro").parent
MAKER = ALLEGRO / "allegro_hand_description"
SHORT = {"simulation": {"duration": 2.0, "settle_s": 0.5}}


def _git_blob(path: Path) -> str:
    data = path.read_bytes()
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def test_the_shipped_allegro_files_are_the_makers_byte_for_byte():
    """Every file under allegro_hand_description/ is listed in sdf/README.md with the git blob id it has upstream."""
    readme = (ALLEGRO.parents[1] / "README.md").read_text()
    listed = dict(re.findall(r"^ *\| `(allegro_hand_description/[^`]+)` \| `([0-9a-f]{40})` \|", readme, flags=re.MULTILINE))
    shipped = {p.relative_to(ALLEGRO).as_posix(): p for p in MAKER.rglob("*") if p.is_file()}
    assert sorted(shipped) == sorted(listed) and len(shipped) == 26
    for name, path in shipped.items():
        assert _git_blob(path) == listed[name], name
    description = (ALLEGRO / "hand.yaml").read_text()
    assert len(description.splitlines()) <= 20 and "grasp" not in yaml.safe_load(description)


def test_the_makers_allegro_holds_the_paper_trajectory_with_every_fingertip_and_draws_its_meshes():
    loop = build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": "allegro"}, **SHORT}))
    metrics = simulate(loop).metrics
    assert metrics["status"] == "ok" and metrics["min_active_contacts"] == 4
    assert metrics["rms_position_error_m"] < 1e-6
    inspector = loop.scene_graph.model_inspector()
    shapes = [inspector.GetShape(g) for g in inspector.GetGeometryIds(GeometrySet(inspector.GetAllGeometryIds()), Role.kIllustration)]
    meshes = [s for s in shapes if isinstance(s, Mesh)]
    files = [Path(m.source().path()) for m in meshes]
    assert len(files) == 21 and all(f.is_file() for f in files)  # the palm, 16 links, 4 tips: opened after the build
    assert all(f.is_relative_to(MAKER) for f in files)


def test_only_the_fingertip_spheres_touch_anything_and_with_every_geometry_kept_the_start_is_refused(tmp_path):
    plant, scene_graph = make_plant(PlantConfig(), "sphere", DiagramBuilder(), hand="allegro")
    inspector = scene_graph.model_inspector()
    description = load_hand("allegro")
    tips = [contact_geometry(plant, inspector, description, finger) for finger in description.fingers]
    assert [inspector.GetName(g) for g in tips] == [f"allegro::link_{k}_tip_collision_1" for k in (3, 7, 11, 15)]
    everything = inspector.GetGeometryIds(GeometrySet(inspector.GetAllGeometryIds()), Role.kProximity)
    boxes = [g for g in everything if g not in tips and "object" not in inspector.GetName(g)]
    assert len(boxes) == 16  # the palm's and every link's but link_13's, whose box the maker left out
    assert all(inspector.CollisionFiltered(box, other) for box in boxes for other in everything if other != box)
    properties = inspector.GetProximityProperties(tips[0])
    assert properties.GetProperty("material", "point_contact_stiffness") == 1.0e5
    assert properties.GetProperty("material", "relaxation_time") == 0.002
    kept = tmp_path / "allegro"
    shutil.copytree(ALLEGRO, kept)
    (kept / "hand.yaml").write_text((kept / "hand.yaml").read_text() + "collisions: all\n")
    with pytest.raises(ModelError, match=r"^at the start 'allegro::link_\d+_collision' and '[a-z_:0-9]+' touch \(\d\.\d\d mm deep\): only the fingertips"):
        build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": str(kept / "hand.yaml")}}))


def test_the_makers_urdf_is_the_same_hand():
    """The URDF's tips are links of their own, welded below the distal links: the same grasp, the same loop."""
    folder = Path(pytest.importorskip("tempfile").mkdtemp())
    shutil.copytree(MAKER, folder / "allegro_hand_description")
    description = yaml.safe_load((ALLEGRO / "hand.yaml").read_text())
    description.update(name="allegro_urdf", model="allegro_hand_description/urdf/allegro_hand_description_right.urdf")
    for finger in description["fingers"]:
        finger["tip"] += "_tip"
    (folder / "hand.yaml").write_text(yaml.safe_dump(description))
    runs = [simulate(build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": hand}, **SHORT}))).metrics
            for hand in ("allegro", str(folder / "hand.yaml"))]  # fmt: skip
    sdf, urdf = runs
    assert urdf["status"] == "ok" and urdf["min_active_contacts"] == 4 and urdf["rms_position_error_m"] < 1e-6
    # The two files differ in their last digits (the URDF's inertias, the lumped tips): the same figures to 10 %.
    assert urdf["max_position_error_m"] == pytest.approx(sdf["max_position_error_m"], rel=0.1)
    shutil.rmtree(folder)


def _copy(tmp_path, edit=None, model=None) -> Path:
    folder = tmp_path / "hand"
    shutil.copytree(ALLEGRO, folder)
    if model is not None:
        path = folder / "allegro_hand_description" / "sdf" / "allegro_hand_description_right.sdf"
        path.write_text(model(path.read_text()))
    if edit is not None:
        description = yaml.safe_load((folder / "hand.yaml").read_text())
        edit(description)
        (folder / "hand.yaml").write_text(yaml.safe_dump(description))
    return folder / "hand.yaml"


def _second_sphere(text: str) -> str:
    return text.replace('<collision name="link_3_collision">',
                        '<collision name="link_3_second"><pose>0 0 0.01 0 0 0</pose><geometry><sphere><radius>0.005</radius></sphere>'
                        '</geometry></collision><collision name="link_3_collision">', 1)  # fmt: skip


@pytest.mark.parametrize(
    "edit, model, says",
    [
        (lambda d: d["fingers"][0].update(contact="nope"), None,
         r"finger 'index': contact geometry 'nope' is not on its tip link 'link_3', whose collision geometries are \['link_3_collision', 'link_3_tip_collision_1'\]$"),
        (None, _second_sphere, r"the tip link 'link_3' of finger 'index' has 2 collision spheres \['link_3_second', 'link_3_tip_collision_1'\]: name the one"),
        (lambda d: d.update(packages={"drake_models": "./missing"}), None, r"package 'drake_models' './missing' not found in "),
        (lambda d: d["fingers"][0].update(contact={"sphere": {"radius": -0.01, "centre": [0, 0, 0.03]}}), None,
         r"finger 'index': contact.sphere.radius must be a positive number \[m\], got -0.01$"),
        (lambda d: d.update(collisions="all"), None, r"at the start 'allegro::link_\d+_collision' and '[^']+' touch"),
        (lambda d: d.pop("contact_properties"), None,
         r"the contact geometry 'allegro::link_3_tip_collision_1' of finger 'index' has no drake:point_contact_stiffness: give the description contact_properties"),
    ],
    ids=["a contact name not on the tip", "two spheres and no name", "a package folder that is not there", "a negative radius",
         "hand geometry touching at the start", "no contact properties anywhere"],  # fmt: skip
)
def test_a_maker_hand_described_wrong_is_refused_in_one_line_with_nothing_written(tmp_path, capsys, edit, model, says):
    path = _copy(tmp_path, edit, model)
    out = tmp_path / "out"
    assert main(["simulate", "--hand", str(path), "--duration", "0.3", "--settle", "0.1", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(says, err), err
    assert not out.exists()


def test_a_declared_contact_sphere_replaces_the_tip_sphere_the_model_has(tmp_path):
    """Declared on link_3 where the maker's sphere is (its centre 26.7 mm along z): the grasp and the loop are the same."""
    path = _copy(tmp_path, lambda d: d["fingers"][0].update(contact={"sphere": {"radius": 0.012, "centre": [0, 0, 0.0267]}}),
                 lambda text: re.sub(r'<collision name="link_3_tip_collision_1">.*?</collision>', "", text, count=1, flags=re.DOTALL))  # fmt: skip
    declared, maker = (build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": hand}, **SHORT})) for hand in (str(path), "allegro"))
    inspector = declared.scene_graph.model_inspector()
    gid = contact_geometry(declared.plant, inspector, declared.hand.description, declared.hand.description.fingers[0])
    assert inspector.GetName(gid) == "allegro::index_contact"
    np.testing.assert_allclose(declared.hand.geometry.p_TipS, maker.hand.geometry.p_TipS, atol=1e-12)
    np.testing.assert_allclose(declared.grasp.q, maker.grasp.q, atol=1e-9)
    metrics = simulate(declared).metrics
    assert metrics["status"] == "ok" and metrics["min_active_contacts"] == 4


#: A three-finger hand in MJCF written for this test: a palm body without a joint (Drake welds it to the world), three
#: fingers of an abduction and two flexion hinges, a sphere at each tip; fingers at 120°, 45 mm from the palm's centre.
MJCF = """<mujoco model="tri">
  <compiler angle="radian"/>
  <worldbody>
    <body name="palm">
      <inertial pos="0 0 0" mass="0.3" diaginertia="1e-4 1e-4 2e-4"/>
      <geom name="palm_box" type="box" size="0.05 0.05 0.004" pos="0 0 -0.004"/>
{fingers}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""
FINGER = """      <body name="f{k}_base" pos="{x:.6f} {y:.6f} 0.015" euler="0 0 {yaw:.6f}">
        <joint name="f{k}_abduction" type="hinge" axis="1 0 0" range="-0.4 0.4" damping="0.01"/>
        <inertial pos="0 0 0" mass="0.005" diaginertia="2e-7 2e-7 2e-7"/>
        <body name="f{k}_proximal">
          <joint name="f{k}_proximal" type="hinge" axis="0 -1 0" range="-1.2 1.6" damping="0.01"/>
          <inertial pos="0 0 0.025" mass="0.015" diaginertia="3.5e-6 3.5e-6 3e-7"/>
          <geom name="f{k}_proximal_capsule" type="capsule" fromto="0 0 0.005 0 0 0.045" size="0.006"/>
          <body name="f{k}_distal" pos="0 0 0.05">
            <joint name="f{k}_distal" type="hinge" axis="0 -1 0" range="-0.2 2.0" damping="0.01"/>
            <inertial pos="0 0 0.02" mass="0.013" diaginertia="2e-6 2e-6 2e-7"/>
            <geom name="f{k}_tip" type="sphere" size="0.01" pos="0 0 0.04"/>
          </body>
        </body>
      </body>"""


def test_a_hand_in_mjcf_loads_plans_its_grasp_and_holds_the_paper_trajectory(tmp_path):
    fingers = "\n".join(FINGER.format(k=k + 1, x=0.045 * math.cos(a), y=0.045 * math.sin(a), yaw=a)
                        for k, a in enumerate((0.0, 2 * math.pi / 3, -2 * math.pi / 3)))  # fmt: skip
    motors = "\n".join(f'    <motor joint="f{k}_{j}" gear="1"/>' for k in (1, 2, 3) for j in ("abduction", "proximal", "distal"))
    (tmp_path / "tri.xml").write_text(MJCF.format(fingers=fingers, motors=motors))
    (tmp_path / "hand.yaml").write_text(yaml.safe_dump({
        "name": "tri", "model": "tri.xml", "palm": {"link": "palm"},
        "fingers": [{"name": f"finger_{k}", "tip": f"f{k}_distal"} for k in (1, 2, 3)],
        "contact_properties": {"stiffness": 1.0e5, "dissipation": 20.0, "relaxation_time": 0.002, "friction": 1.0},
    }))  # fmt: skip
    loop = build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": str(tmp_path / "hand.yaml")}, **SHORT}))
    assert loop.hand.n == 9 and loop.hand.joint_names[:3] == ["finger_1_f1_abduction", "finger_1_f1_proximal", "finger_1_f1_distal"]
    metrics = simulate(loop).metrics
    assert metrics["status"] == "ok" and metrics["min_active_contacts"] == 3 and metrics["rms_position_error_m"] < 1e-6
    posed = yaml.safe_load((tmp_path / "hand.yaml").read_text())
    posed["palm"]["pose"] = {"xyz": [0, 0, 0.01], "rpy": [0, 0, 0]}
    (tmp_path / "hand.yaml").write_text(yaml.safe_dump(posed))
    with pytest.raises(ModelError, match=r"the model welds the palm 'palm' to the world itself \(an MJCF body without a joint\)"):
        build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": str(tmp_path / "hand.yaml")}}), build=False)
