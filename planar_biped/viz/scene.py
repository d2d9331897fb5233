"""The biped and its overlays in a meshcat viewer, and the whole playback as one animation.

The robot is drawn by ``pinocchio.visualize.MeshcatVisualizer`` from the URDF's visual
geometry (its meshes too, e.g. G1's from example-robot-data), on the trunk-rooted full model,
reduced like it (``Biped.visual_model``). Around it: the ground (a flat box), the
footprints of the stance feet (each appears when its foot lands), the support foot's
heel-toe segment with end markers, the centre of pressure (a small sphere) and the push
(an arrow pointing at the trunk's centre of mass while it acts). Nothing here calls
meshcat's ``get_image()``: it blocks forever without a browser.

World frame: x forward, y lateral (left legs at +y), z up; the camera looks from -y.
"""

from __future__ import annotations

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from ..errors import ParameterError
from ..model.biped import Biped
from .playback import Playback

#: Scene paths (under meshcat's root "/meshcat").
ROBOT_NODE = "pinocchio"
PUSH_NODE = "overlay/push"
COP_NODE = "overlay/cop"
SUPPORT_NODE = "overlay/support"
FOOTPRINT_NODE = "overlay/footprints"
GROUND_NODE = "overlay/ground"
CAMERA_NODE = "/Cameras/default"
ROOT_NODE = "/meshcat"

#: The overlays sit in front of the robot (seen from -y) so the legs never hide them [m].
OVERLAY_Y = -0.14
#: By default the camera looks at (trunk x, 0, CAMERA_HEIGHT) from CAMERA_DISTANCE along -y [m].
#: meshcat 0.3.2's orbit controls always aim at the three.js origin and it has no command to
#: move that target, so the camera stays put and the scene's root node "/meshcat" (the
#: world frame of everything drawn) is shifted by -(trunk x, 0, CAMERA_HEIGHT) instead.
CAMERA_HEIGHT = 0.6
CAMERA_DISTANCE = 1.7
#: Width of a footprint under a foot drawn by a mesh [m].
FOOTPRINT_WIDTH = 0.08
#: Colours (0xRRGGBB), chosen away from the links' blue/orange/green hues.
GROUND_COLOUR = 0xB8B8B8
FOOTPRINT_COLOUR = 0x505050
SUPPORT_COLOUR = 0x111111
COP_COLOUR = 0xF0E000
PUSH_COLOUR = 0xE00000


def _pose(x: float, y: float, z: float, pitch: float = 0.0) -> np.ndarray:
    """Homogeneous transform [m, rad]: rotation about y by ``pitch``, then translation."""
    T = tf.rotation_matrix(pitch, [0.0, 1.0, 0.0])
    T[:3, 3] = (x, y, z)
    return T


class BipedScene:
    """The biped and its overlays in one meshcat viewer.

    Args:
        biped: the robot (its URDF gives the visual geometry).
        vis: a connected ``meshcat.Visualizer`` (e.g. ``LocalServer().visualizer``).
        follow: move the camera along with the robot (else it stays at the start).
        camera_distance: from the camera to the plane of the robot [m], > 0 (smaller: robot larger).
        camera_height: height of the point the camera aims at [m].
    """

    def __init__(self, biped: Biped, vis: meshcat.Visualizer, follow: bool = True,
                 camera_distance: float = CAMERA_DISTANCE, camera_height: float = CAMERA_HEIGHT):
        if not (np.isfinite(camera_distance) and camera_distance > 0):
            raise ParameterError(f"camera_distance must be a positive number of metres, got {camera_distance}")
        if not np.isfinite(camera_height):
            raise ParameterError(f"camera_height must be a finite number of metres, got {camera_height}")
        self.camera_height = float(camera_height)
        self.biped = biped
        self.vis = vis
        self.follow = follow
        self.camera_distance = float(camera_distance)
        self.geom_model = biped.visual_model()
        self.robot = MeshcatVisualizer(biped.full, None, self.geom_model)
        self.robot.initViewer(viewer=vis, open=False, loadModel=False)
        self.robot.loadViewerModel(rootNodeName=ROBOT_NODE)

    def node_names(self) -> dict[str, str]:
        """Visual geometry name -> its meshcat path (below "/meshcat")."""
        return {g.name: self.robot.getViewerNodeName(g, pin.GeometryType.VISUAL)
                for g in self.geom_model.geometryObjects}

    def _foot_track(self, side: str) -> tuple[float, float]:
        """(y [m], width [m]) of ``side``'s foot as drawn: its visual box's lateral offset and size.

        A foot drawn by a mesh gets a footprint of ``FOOTPRINT_WIDTH`` under its ankle.
        """
        full = self.biped.full
        ankle = full.getJointId(self.biped.spec.joint(side, "ankle"))
        for g in self.geom_model.geometryObjects:
            if g.parentJoint == ankle and hasattr(g.geometry, "halfSide"):
                return float(g.placement.translation[1]), 2.0 * float(g.geometry.halfSide[1])
        data = full.createData()
        pin.forwardKinematics(full, data, pin.neutral(full))
        return float(data.oMi[ankle].translation[1]), FOOTPRINT_WIDTH

    # -- static objects -----------------------------------------------------------
    def _add_static(self, pb: Playback, arrow_length: float) -> None:
        vis, foot = self.vis, self.biped.foot
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        # A grey background: meshcat's default blue gradient has the trunk's hue.
        vis["/Background"].set_property("top_color", [0.96, 0.96, 0.96])
        vis["/Background"].set_property("bottom_color", [0.78, 0.78, 0.80])
        # Long enough that its ends stay out of view (the camera sees about +-1.5 m at the robot).
        x_lo = float(min(pb.q[:, 0].min(), pb.x_sole.min())) - 4.0
        x_hi = float(max(pb.q[:, 0].max(), pb.x_sole.max())) + 4.0
        vis[GROUND_NODE].set_object(mg.Box([x_hi - x_lo, 0.8, 0.02]), mg.MeshLambertMaterial(color=GROUND_COLOUR))
        vis[GROUND_NODE].set_transform(_pose(0.5 * (x_lo + x_hi), 0.0, -0.01))
        centre = 0.5 * (foot.heel_x + foot.toe_x)
        for i, (_, x, side) in enumerate(pb.footprints):
            # Under the foot that landed there, as wide as its sole (the foot hides it while it stands).
            y, width = self._foot_track(side)
            node = vis[f"{FOOTPRINT_NODE}/{i}"]
            node.set_object(mg.Box([foot.length, width, 0.002]), mg.MeshLambertMaterial(color=FOOTPRINT_COLOUR))
            node.set_transform(_pose(x + centre, y, 0.001))
        # Support foot: a bar from heel to toe with a marker at each end.
        black = mg.MeshLambertMaterial(color=SUPPORT_COLOUR)
        vis[f"{SUPPORT_NODE}/bar"].set_object(mg.Box([foot.length, 0.01, 0.006]), black)
        vis[f"{SUPPORT_NODE}/bar"].set_transform(_pose(centre, 0.0, 0.003))
        for name, x in (("heel", foot.heel_x), ("toe", foot.toe_x)):
            vis[f"{SUPPORT_NODE}/{name}"].set_object(mg.Box([0.012, 0.03, 0.03]), black)
            vis[f"{SUPPORT_NODE}/{name}"].set_transform(_pose(x, 0.0, 0.015))
        vis[COP_NODE].set_object(mg.Sphere(0.018), mg.MeshLambertMaterial(color=COP_COLOUR))
        # Arrow along local +x ending at the node's origin (the push point); meshcat's
        # cylinder axis is its local y, hence the quarter turn about z.
        red = mg.MeshLambertMaterial(color=PUSH_COLOUR)
        head = min(0.08, 0.4 * arrow_length)
        shaft = vis[f"{PUSH_NODE}/shaft"]
        shaft.set_object(mg.Cylinder(arrow_length - head, radius=0.012), red)
        shaft.set_transform(tf.translation_matrix([-arrow_length + 0.5 * (arrow_length - head), 0, 0])
                            @ tf.rotation_matrix(-np.pi / 2, [0, 0, 1]))
        tip = vis[f"{PUSH_NODE}/head"]
        tip.set_object(mg.Cylinder(head, radiusTop=0.0, radiusBottom=0.035), red)
        tip.set_transform(tf.translation_matrix([-0.5 * head, 0, 0]) @ tf.rotation_matrix(-np.pi / 2, [0, 0, 1]))

    # -- per-frame poses ----------------------------------------------------------
    def root_transform(self, camera_x: float) -> np.ndarray:
        """Pose of the world frame ("/meshcat") in the viewer when the camera aims at x = camera_x [m]."""
        return tf.translation_matrix([-camera_x, 0.0, -self.camera_height])

    def camera_x(self, pb: Playback) -> np.ndarray:
        """The world x [m] the camera aims at in each frame."""
        # A moving average of the trunk x over ~0.6 s of simulated time keeps the camera
        # from bobbing with every step.
        x = pb.q[:, 0]
        if not self.follow:
            return np.full_like(x, x[0])
        half = max(1, int(round(0.3 / (pb.speed / pb.fps))))
        padded = np.pad(x, half, mode="edge")
        return np.convolve(padded, np.ones(2 * half + 1) / (2 * half + 1), mode="valid")

    def _overlay_frame(self, target, pb: Playback, k: int, camera_x: float) -> None:
        """Send frame k's overlay poses to ``target`` (a Visualizer or an animation frame)."""
        target[f"/meshcat/{SUPPORT_NODE}"].set_transform(_pose(pb.x_sole[k], OVERLAY_Y, 0.0))
        cop = pb.cop[k]
        target[f"/meshcat/{COP_NODE}"].set_transform(_pose(cop if np.isfinite(cop) else pb.x_sole[k],
                                                           OVERLAY_Y, 0.018))
        fx, fz = pb.push[k]
        target[f"/meshcat/{PUSH_NODE}"].set_transform(
            _pose(pb.push_point[k, 0], OVERLAY_Y, pb.push_point[k, 1], np.arctan2(-fz, fx)))
        target[ROOT_NODE].set_transform(self.root_transform(camera_x))

    def load(self, pb: Playback, play: bool = True, arrow_scale: float = 1e-3) -> Animation:
        """Draw the scene and send the whole playback as one meshcat animation.

        Args:
            pb: the resampled run (``playback.resample``).
            play: start playing as soon as a browser shows it.
            arrow_scale: arrow length per newton of the run's largest push [m/N] (clamped
                to [0.15, 0.8] m; the push is constant while it acts).

        Returns:
            The animation sent.
        """
        peak = float(np.max(np.linalg.norm(pb.push, axis=1)))
        self._add_static(pb, float(np.clip(peak * arrow_scale, 0.15, 0.8)))
        # The camera sits camera_distance in front of its target, looking along +y (the
        # "rotated" node is three.js's y-up frame: its +z is the world's -y).
        self.vis[f"{CAMERA_NODE}/rotated/<object>"].set_property("position", [0.0, 0.0, self.camera_distance])
        camera_x = self.camera_x(pb)
        self.show_frame(pb, 0, camera_x[0])
        anim = Animation(default_framerate=pb.fps)
        for k in range(pb.n_frames):
            with anim.at_frame(self.vis, k) as frame:
                self._robot_frame(frame, pb.q[k])
                self._overlay_frame(frame, pb, k, camera_x[k])
        # Visibility tracks only where it changes (plus both ends), to keep the file small.
        shown = {PUSH_NODE: np.linalg.norm(pb.push, axis=1) > 0, COP_NODE: np.isfinite(pb.cop)}
        for i, (t_on, _, _) in enumerate(pb.footprints):
            shown[f"{FOOTPRINT_NODE}/{i}"] = pb.t >= t_on - 1e-12
        for node, flags in shown.items():
            # A change at frame k is keyed half a frame early: boolean tracks are stepwise, and
            # a seek to frame k's time (rounded to float32 in three.js) then lands clearly after it.
            keys = [(0.0, flags[0]), (float(pb.n_frames - 1), flags[-1])]
            keys += [(k - 0.5, flags[k]) for k in np.flatnonzero(flags[1:] != flags[:-1]) + 1]
            for key_frame, value in keys:
                with anim.at_frame(self.vis, key_frame) as frame:
                    frame[f"/meshcat/{node}"].set_property("visible", "boolean", bool(value))
            self.vis[node].set_property("visible", bool(flags[0]))
        self.vis.set_animation(anim, play=play, repetitions=1)
        return anim

    def _robot_frame(self, target, q: np.ndarray) -> None:
        # Pinocchio's visualizer writes through self.robot.viewer; pointing it at an animation
        # frame records the link poses as keyframes instead of sending them.
        real = self.robot.viewer
        self.robot.viewer = target
        try:
            self.robot.display(q)
        finally:
            self.robot.viewer = real

    def show_frame(self, pb: Playback, k: int, camera_x: float | None = None) -> None:
        """Pose the scene at frame k directly (no animation)."""
        self.robot.display(pb.q[k])
        self._overlay_frame(self.vis, pb, k, float(pb.q[k, 0]) if camera_x is None else camera_x)


