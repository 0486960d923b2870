"""A self-contained HTML 3-D replay of a closed-loop run, drawn by Meshcat.

The hand and the object are drawn from their SDF illustration geometry, the
fingertip contact forces as arrows, and the desired object pose X_WO_desired as a
translucent triad (x red, y green, z blue). The run is recorded into a Meshcat
animation and saved with ``Meshcat.StaticHtml()``, which inlines the viewer's
JavaScript, so the file opens in a browser with no server and no network.

A replay is attached to a closed loop before its diagram is built::

    loop = build_closed_loop(config, build=False)
    replay = attach_replay(loop)
    loop.build()
    result = simulate(loop)
    replay.write_html("replay.html")
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Cylinder,
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import LeafSystem

from cybhand_drake.atomic import write_text
from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import ClosedLoop, build_closed_loop
from cybhand_drake.errors import ResultsError
from cybhand_drake.simulation import SimulationResult, simulate

__all__ = ["PUBLISH_PERIOD", "FORCE_SCALE", "DesiredPoseTriad", "Replay", "attach_replay", "record_replay"]

#: Period of the recorded frames [s]; 30 frames per simulated second keep the file small.
PUBLISH_PERIOD = 1 / 30
#: Force per metre of contact-force arrow [N/m]: the 2 N squeeze draws a 20 mm arrow.
FORCE_SCALE = 100.0
#: Length of the desired-pose triad's axes, as a multiple of the object's largest half size.
TRIAD_SCALE = 1.6
#: Opacity of the desired-pose triad.
TRIAD_ALPHA = 0.5
DESIRED_POSE_PATH = "object_pose_desired"
#: Where the viewer's camera starts, relative to the object at rest [m], in W: a
#: three-quarter view from above, close enough that the 10 cm hand fills the view.
CAMERA_OFFSET = (0.16, -0.22, 0.12)


class DesiredPoseTriad(LeafSystem):
    """Draws the desired object pose as a translucent triad in Meshcat.

    Input port ``object_pose_desired``: (6,) (p_WO [m], roll-pitch-yaw [rad]) of the
    desired object pose in W, as the trajectory source outputs it. Every
    ``publish_period`` [s] the triad at ``path`` is moved to that pose, and the pose
    is added to the Meshcat recording at the current time.
    """

    def __init__(self, meshcat: Meshcat, path: str, axis_length: float, publish_period: float):
        super().__init__()
        self._meshcat = meshcat
        self._path = path
        self._pose_port = self.DeclareVectorInputPort("object_pose_desired", 6)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        radius = axis_length / 40
        # Each axis is a cylinder along its body z, turned onto the triad's x, y or z.
        turns = (RotationMatrix.MakeYRotation(np.pi / 2), RotationMatrix.MakeXRotation(-np.pi / 2), RotationMatrix())
        for k, (name, R) in enumerate(zip("xyz", turns)):
            color = np.eye(3)[k]
            axis = f"{path}/{name}"
            meshcat.SetObject(axis, Cylinder(radius, axis_length), Rgba(*color, TRIAD_ALPHA))
            meshcat.SetTransform(axis, RigidTransform(R, 0.5 * axis_length * np.eye(3)[k]))

    def _publish(self, context):
        pose = self._pose_port.Eval(context)
        X_WO_desired = RigidTransform(RollPitchYaw(pose[3:]), pose[:3])
        self._meshcat.SetTransform(self._path, X_WO_desired, context.get_time())


class Replay:
    """A Meshcat recording of a closed loop; see :func:`attach_replay`.

    Attributes:
        meshcat: the Meshcat instance the run is drawn in.
    """

    def __init__(self, meshcat: Meshcat):
        self.meshcat = meshcat

    def write_html(self, path: str | Path) -> Path:
        """Stop the recording and write it as one self-contained HTML file.

        Args:
            path: the file to write; its folder must exist.

        Returns:
            the path written.

        Raises:
            ResultsError: the folder of ``path`` does not exist.
        """
        path = _writable(path)
        self.meshcat.StopRecording()
        self.meshcat.PublishRecording()
        write_text(path, self.meshcat.StaticHtml())
        return path


def attach_replay(loop: ClosedLoop, meshcat: Meshcat | None = None) -> Replay:
    """Add the Meshcat drawing of a closed loop to its builder and start recording.

    Args:
        loop: a closed loop not built yet (``build_closed_loop(config, build=False)``).
        meshcat: where to draw; default: a new Meshcat on an ephemeral local port,
            so that several runs on one machine never compete for a port.

    Raises:
        ResultsError: the loop's diagram is already built.
    """
    if loop.builder is None:
        raise ResultsError("a replay must be attached before the loop is built: use build_closed_loop(config, build=False)")
    if meshcat is None:
        meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    builder = loop.builder
    MeshcatVisualizer.AddToBuilder(
        builder, loop.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=PUBLISH_PERIOD)
    )
    ContactVisualizer.AddToBuilder(
        builder,
        loop.plant,
        meshcat,
        ContactVisualizerParams(publish_period=PUBLISH_PERIOD, newtons_per_meter=FORCE_SCALE),
    )
    triad = builder.AddNamedSystem(
        "desired_pose_triad",
        DesiredPoseTriad(
            meshcat,
            DESIRED_POSE_PATH,
            axis_length=TRIAD_SCALE * float(np.max(loop.hand.geometry.object_half_size)),
            publish_period=PUBLISH_PERIOD,
        ),
    )
    builder.Connect(loop.source.GetOutputPort("object_pose_desired"), triad.GetInputPort("object_pose_desired"))
    target = loop.grasp.X_WO.translation()
    meshcat.SetCameraPose(target + np.asarray(CAMERA_OFFSET), target)
    for clutter in ("/Grid", "/Axes"):
        meshcat.SetProperty(clutter, "visible", False)
    meshcat.StartRecording(frames_per_second=1 / PUBLISH_PERIOD, set_visualizations_while_recording=False)
    return Replay(meshcat)


def _writable(path: str | Path) -> Path:
    path = Path(path)
    if not path.parent.is_dir():
        raise ResultsError(f"cannot write the replay {path}: folder {path.parent} does not exist")
    return path


def record_replay(
    config: ScenarioConfig, path: str | Path, duration: float | None = None
) -> tuple[SimulationResult, Path]:
    """Simulate a scenario with the Meshcat drawing attached and write the HTML replay.

    Args:
        config: the scenario.
        path: the HTML file to write; its folder must exist.
        duration: simulated time [s]; default from the scenario.

    Returns:
        (SimulationResult, Path): the run and the file written.
    """
    path = _writable(path)  # fail before a run of many seconds, not after it
    loop = build_closed_loop(config, build=False)
    replay = attach_replay(loop)
    loop.build()
    result = simulate(loop, duration)
    return result, replay.write_html(path)
