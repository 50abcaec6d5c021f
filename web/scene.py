"""One browser's 3D scene: the HEHA bodies (mjviser) and the gait overlays.

The bodies are drawn from a display copy of the patient's model built on flat ground: the
slope only tilts the ground plane, so a recorded ``qpos`` from any slope poses the same bodies,
and changing the slope never rebuilds the meshes; only the ground grid is tilted. mjviser
keeps the camera on the trunk by moving the world (its ``/fixed_bodies`` frame) against it;
every overlay hangs under that frame, in world metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import viser
from mjviser import ViserMujocoScene

from exogait.models.heha import HEHA, SIDES, build
from exogait.models.patient import Patient, Terrain

OVERLAY = "/fixed_bodies/exogait"
FORCE_ARROW_M_PER_BW = 1.0
"""Crutch force arrows: 1 m of arrow per body weight of load (25 % BW is 25 cm)."""
TIP_DOWN_N = 5.0
FOOT_DOWN_M = 0.01
GROUND = "/fixed_bodies/world/ground"
"""mjviser's name for the ground plane of the display model (body "world", geom "ground")."""
CAMERA_POSITION = (0.6, -3.2, 0.5)
"""Side view from the patient's right, relative to the trunk (mjviser moves the world)."""
HIDDEN_SITE_GROUP = 4
"""A site group mjviser (like MuJoCo's viewer) hides by default."""
DETAILED_ENVIRONMENT_INTENSITY = 0.8
"""mjviser's own environment-map intensity, restored when detailed lighting is chosen."""


@dataclass(frozen=True)
class Pose:
    """What one displayed frame needs: the posture and what the sensors read."""

    qpos: np.ndarray
    com: np.ndarray
    crutch_force: tuple[float, float]
    phase: int | None = None
    step: int | None = None


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points in order (Andrew's monotone chain); fewer than 3 as given."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0:
                    break
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _loop(points: np.ndarray) -> np.ndarray:
    """Line segments (n, 2, 3) closing a polygon, or none."""
    if len(points) < 2:
        return np.zeros((0, 2, 3))
    return np.stack([points, np.roll(points, -1, axis=0)], axis=1)


class HehaScene:
    """The scene of one client: bodies, slope, CoM, support polygon, DMP path, crutch forces."""

    def __init__(
        self,
        client: viser.ClientHandle,
        patient: Patient,
        slope_deg: float,
        detailed_lighting: bool = False,
    ) -> None:
        self.client = client
        self.patient = patient
        # A display model of its own: mjviser rescales the model's visual settings, and the
        # episodes' cached models must never change.
        self.heha: HEHA = build(patient, Terrain(0.0))
        model = self.heha.model
        # The sensor sites (IMU, ankles, crutch tips) are markers for the controller, not for
        # the clinician: a hidden group keeps mjviser from drawing and streaming them.
        model.site_group[:] = HIDDEN_SITE_GROUP
        self.data = mujoco.MjData(model)
        self.bodies = ViserMujocoScene(client, model, num_envs=1)  # type: ignore[arg-type]
        self.weight_n = self.heha.total_mass_kg * 9.81
        self._path_step: int | None = None
        self._slope_rad = 0.0
        scene = client.scene
        self.com = scene.add_icosphere(f"{OVERLAY}/com", radius=0.035, color=(230, 60, 60))
        self.com_ground = scene.add_icosphere(
            f"{OVERLAY}/com_ground", radius=0.025, color=(230, 60, 60), opacity=0.6
        )
        self.com_drop = scene.add_line_segments(
            f"{OVERLAY}/com_drop", np.zeros((1, 2, 3)), (230, 60, 60), thickness=0.006
        )
        self.support = scene.add_line_segments(
            f"{OVERLAY}/support", np.zeros((1, 2, 3)), (40, 160, 60), thickness=0.012
        )
        self.forces = scene.add_line_segments(
            f"{OVERLAY}/crutch_forces", np.zeros((2, 2, 3)), (255, 140, 0), thickness=0.02
        )
        self.path = scene.add_line_segments(
            f"{OVERLAY}/dmp_path", np.zeros((1, 2, 3)), (50, 90, 230), thickness=0.008
        )
        self.goal = scene.add_icosphere(f"{OVERLAY}/goal", radius=0.03, color=(50, 90, 230))
        self.goal_label = scene.add_label(f"{OVERLAY}/goal_label", "", font_screen_scale=0.8)
        self.set_slope(slope_deg)
        self.set_lighting(detailed_lighting)
        client.camera.position = CAMERA_POSITION
        client.camera.look_at = (0.0, 0.0, -0.1)

    def set_slope(self, slope_deg: float) -> None:
        """Tilt the ground: mjviser draws the display model's flat plane as an infinite grid;
        the same grid is redrawn rising along +x at the slope angle."""
        self._slope_rad = a = math.radians(slope_deg)
        self.client.scene.add_grid(
            GROUND,
            infinite_grid=True,
            fade_distance=50.0,
            shadow_opacity=0.2,
            plane_opacity=0.4,
            plane_color=(200, 190, 170),
            wxyz=(math.cos(-a / 2), 0.0, math.sin(-a / 2), 0.0),
        )

    def set_lighting(self, detailed: bool) -> None:
        """Detailed: mjviser's environment map and shadow-casting lights. Plain (the default):
        neither. A browser rendering in software (no GPU: some clinic PCs and remote desktops,
        and every headless test browser here) draws a frame of the detailed scene in seconds
        under load, and viser's client applies the panel's updates (job progress, curves)
        only between frames while poses stream, so they would lag that much."""
        scene = self.client.scene
        if detailed:
            scene.configure_environment_map(environment_intensity=DETAILED_ENVIRONMENT_INTENSITY)
        else:
            scene.configure_environment_map(hdri=None)
        scene.configure_default_lights(True, cast_shadow=detailed)

    @property
    def slope_deg(self) -> float:
        return math.degrees(self._slope_rad)

    def ground_z(self, x: float) -> float:
        return x * math.tan(self._slope_rad)

    def show(self, pose: Pose, swing_path: np.ndarray | None, swing_side: str | None,
             goal_text: str = "") -> None:  # fmt: skip
        """Pose the bodies and move every overlay to this frame."""
        model, data = self.heha.model, self.data
        data.qpos[:] = pose.qpos
        mujoco.mj_kinematics(model, data)
        with self.client.atomic():
            self.bodies.update_from_mjdata(data)
            com = np.asarray(pose.com, dtype=float)
            ground = np.array([com[0], com[1], self.ground_z(com[0]) + 0.002])
            self.com.position = com
            self.com_ground.position = ground
            self.com_drop.points = np.array([[com, ground]])
            self.support.points = self._support_polygon(pose)
            self.forces.points = self._force_arrows(pose)
            self._show_path(pose, swing_path, swing_side, goal_text)

    def _support_polygon(self, pose: Pose) -> np.ndarray:
        """The convex hull of the foot plates and crutch tips on the ground, at ground height."""
        model, data = self.heha.model, self.data
        points = []
        for side in SIDES:
            g = self.heha.foot_geoms[side]
            half = model.geom_size[g]
            corners = np.array([[sx * half[0], sy * half[1], -half[2]]
                                for sx in (-1, 1) for sy in (-1, 1)])  # fmt: skip
            world = data.geom_xpos[g] + corners @ data.geom_xmat[g].reshape(3, 3).T
            if min(p[2] - self.ground_z(p[0]) for p in world) < FOOT_DOWN_M:
                points.extend(world[:, :2])
        for i, side in enumerate(SIDES):
            if pose.crutch_force[i] > TIP_DOWN_N:
                points.append(data.site_xpos[self.heha.site[f"tip_{side}"]][:2].copy())
        hull = _convex_hull(np.array(points)) if points else np.zeros((0, 2))
        if len(hull) == 0:
            return np.zeros((1, 2, 3))
        xyz = np.column_stack([hull, [self.ground_z(x) + 0.004 for x in hull[:, 0]]])
        loop = _loop(xyz)
        return loop if len(loop) else np.zeros((1, 2, 3))

    def _force_arrows(self, pose: Pose) -> np.ndarray:
        """From each crutch tip up the crutch, as long as its load in body weights."""
        data = self.data
        arrows = []
        for i, side in enumerate(SIDES):
            tip = data.site_xpos[self.heha.site[f"tip_{side}"]].copy()
            shoulder = data.xpos[self.heha.body[f"arm_{side}"]]
            axis = shoulder - tip
            axis /= max(float(np.linalg.norm(axis)), 1e-9)
            length = FORCE_ARROW_M_PER_BW * max(pose.crutch_force[i], 0.0) / self.weight_n
            arrows.append([tip, tip + length * axis])
        return np.array(arrows)

    def _show_path(self, pose: Pose, path: np.ndarray | None, side: str | None, text: str) -> None:
        visible = path is not None and side is not None and len(path) > 1
        self.path.visible = self.goal.visible = self.goal_label.visible = visible
        if not visible or pose.step == self._path_step:
            return
        self._path_step = pose.step
        y = float(self.data.site_xpos[self.heha.site[f"ankle_{side}"]][1])
        xyz = np.column_stack([path[:, 0], np.full(len(path), y), path[:, 1]])
        self.path.points = np.stack([xyz[:-1], xyz[1:]], axis=1)
        self.goal.position = xyz[-1]
        self.goal_label.position = xyz[-1] + np.array([0.0, 0.0, 0.08])
        self.goal_label.text = text
