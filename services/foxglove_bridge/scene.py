"""The 3D scene of a trial as Foxglove scene entities (pure: built from the track, the vehicle
state and the obstacles hit so far). Frames: "world" is the track's ENU frame (x east, y north,
z up, as schemas.VehicleState), "vehicle" the body frame (x forward, y left, z up) at the
vehicle's reference point."""

from __future__ import annotations

import math

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Vector3,
)

from schemas import VehicleState
from world.track import Track

from .params import BridgeParams

WORLD = "world"
VEHICLE = "vehicle"
GREY = Color(r=0.55, g=0.55, b=0.55, a=1.0)
WHITE = Color(r=1.0, g=1.0, b=1.0, a=1.0)
GREEN = Color(r=0.1, g=0.8, b=0.1, a=1.0)
RED = Color(r=0.9, g=0.1, b=0.1, a=1.0)
TAN = Color(r=0.55, g=0.5, b=0.3, a=0.9)


def quaternion(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> tuple[float, ...]:
    """(x, y, z, w): ENU body orientation from yaw (left +), pitch (nose down +) and roll (right
    side down +) of the vehicle model: rotations about z, then y (nose down is a positive turn
    about the body's left axis), then x (right side down is positive about the forward axis)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def road_lines(track: Track, step_m: float) -> list[list[tuple[float, float]]]:
    """The centre line and the two road edges (10 m each side), sampled every step_m."""
    n = max(2, math.ceil(track.length_m / step_m) + 1)
    stations = [float(s) for s in np.linspace(0.0, track.length_m, n)]
    hw = track.half_width_m
    return [
        [track.at(s)[:2] for s in stations],
        [track.offset_point(s, hw) for s in stations],
        [track.offset_point(s, -hw) for s in stations],
    ]


def obstacles(track: Track, hit: set[int]) -> list[tuple[float, float, bool]]:
    """(x, y, hit) of every obstacle."""
    return [(x, y, i in hit) for i, (x, y) in enumerate(track.obstacle_xy())]


def _line(points: list[tuple[float, float]], color: Color, width_m: float) -> LinePrimitive:
    return LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
        thickness=width_m,
        scale_invariant=False,
        points=[Point3(x=x, y=y, z=0.0) for x, y in points],
        color=color,
    )


def track_scene(track: Track, p: BridgeParams, hit: set[int]) -> SceneUpdate:
    """The road (edges and centre line) and the obstacles, red once hit."""
    centre, left, right = road_lines(track, p.line_step_m)
    road = SceneEntity(
        frame_id=WORLD,
        id="road",
        lines=[_line(centre, WHITE, 0.3), _line(left, GREY, 0.5), _line(right, GREY, 0.5)],
    )
    obstacle_entity = SceneEntity(
        frame_id=WORLD,
        id="obstacles",
        cylinders=[
            CylinderPrimitive(
                pose=Pose(
                    position=Vector3(x=x, y=y, z=p.obstacle_height_m / 2),
                    orientation=Quaternion(w=1.0),
                ),
                size=Vector3(
                    x=2 * track.obstacle_radius_m,
                    y=2 * track.obstacle_radius_m,
                    z=p.obstacle_height_m,
                ),
                bottom_scale=1.0,
                top_scale=1.0,
                color=RED if was_hit else GREEN,
            )
            for x, y, was_hit in obstacles(track, hit)
        ],
    )
    return SceneUpdate(entities=[road, obstacle_entity])


def vehicle_transform(st: VehicleState) -> FrameTransform:
    return FrameTransform(
        parent_frame_id=WORLD,
        child_frame_id=VEHICLE,
        translation=Vector3(x=st.x_m, y=st.y_m, z=0.0),
        rotation=Quaternion(
            **dict(zip("xyzw", quaternion(st.yaw_rad, st.pitch_rad, st.roll_rad), strict=True))
        ),
    )


def vehicle_scene(p: BridgeParams) -> SceneUpdate:
    """A box in the vehicle frame (it moves with the transform)."""
    length, width, height = p.vehicle_box_m
    box = CubePrimitive(
        pose=Pose(position=Vector3(x=0.0, y=0.0, z=height / 2), orientation=Quaternion(w=1.0)),
        size=Vector3(x=length, y=width, z=height),
        color=TAN,
    )
    return SceneUpdate(
        entities=[SceneEntity(frame_id=VEHICLE, id="vehicle", frame_locked=True, cubes=[box])]
    )
