"""The driver's camera: where the eye is for a vehicle pose, and where a point of the world lands
on the screen. The page (static/scene.js) places its three.js camera by the same rule; the tests
check screenshots against `project`.

Frames: the track's ENU frame (x east, y north, z up; schemas.VehicleState). The vehicle's yaw is
positive to the left, pitch positive nose down, roll positive right side down (vehicle model).
The page works in three.js coordinates (X east, Y up, Z south): (x, y, z)_ENU -> (x, z, -y).
The view is the vehicle's body frame (yaw, then pitch, then roll) tilted down by
``tilt_down_deg``, from the eye point ``eye_forward_m`` ahead, ``eye_left_m`` left and
``eye_height_m`` above the road below the vehicle's reference point.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .params import CameraParams

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Pose:
    x_m: float
    y_m: float
    yaw_rad: float
    pitch_rad: float = 0.0
    roll_rad: float = 0.0


def vertical_fov_rad(cam: CameraParams, aspect: float) -> float:
    """The vertical field of view that gives the configured horizontal one at this aspect."""
    return 2.0 * math.atan(math.tan(math.radians(cam.horizontal_fov_deg) / 2.0) / aspect)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_rotation(pose: Pose) -> np.ndarray:
    """Vehicle body -> three.js world (Euler order YXZ, as the page sets it)."""
    return _ry(pose.yaw_rad - math.pi / 2.0) @ _rx(-pose.pitch_rad) @ _rz(-pose.roll_rad)


def eye_point(pose: Pose, cam: CameraParams) -> Vec3:
    """The eye in ENU."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    x = pose.x_m + cam.eye_forward_m * c - cam.eye_left_m * s
    y = pose.y_m + cam.eye_forward_m * s + cam.eye_left_m * c
    return (x, y, cam.eye_height_m)


def _to_three(p: Iterable[float]) -> np.ndarray:
    x, y, z = p
    return np.array([x, z, -y])


def project(
    points_enu: Iterable[Vec3], pose: Pose, cam: CameraParams, width_px: int, height_px: int
) -> list[tuple[float, float] | None]:
    """Pixel (u right, v down, origin top-left) of each ENU point, None behind the eye."""
    aspect = width_px / height_px
    f = 1.0 / math.tan(vertical_fov_rad(cam, aspect) / 2.0)
    rot = body_rotation(pose) @ _rx(-math.radians(cam.tilt_down_deg))
    eye = _to_three(eye_point(pose, cam))
    out: list[tuple[float, float] | None] = []
    for p in points_enu:
        local = rot.T @ (_to_three(p) - eye)
        depth = -local[2]  # the camera looks down its -Z
        if depth <= cam.near_m:
            out.append(None)
            continue
        x_ndc = f / aspect * local[0] / depth
        y_ndc = f * local[1] / depth
        out.append(((x_ndc + 1.0) / 2.0 * width_px, (1.0 - y_ndc) / 2.0 * height_px))
    return out


def vehicle_point(
    pose: Pose, cam: CameraParams, forward_m: float, left_m: float, up_m: float
) -> Vec3:
    """A point fixed to the vehicle (e.g. the hook), given from the eye point, in ENU; for a
    level vehicle (pitch and roll 0)."""
    ex, ey, ez = eye_point(pose, cam)
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    return (ex + forward_m * c - left_m * s, ey + forward_m * s + left_m * c, ez + up_m)
