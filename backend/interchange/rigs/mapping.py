"""What a rig recording's fields mean to aclab: one pydantic model, so a bad mapping is a 422 naming the field.

Defaults follow the common Phantom Omni / Touch drivers: the OpenHaptics-based ROS drivers `omni_common`
(ROS 1, Geomagic_Touch_ROS_Drivers) and its ROS 2 port `Geomagic_Touch_ROS2` both publish, under the
parameter `omni_name` (default "phantom"), `/phantom/pose` (geometry_msgs/PoseStamped, metres: the driver
divides its mm by 1000), `/phantom/joint_states` (sensor_msgs/JointState: waist, shoulder, elbow, yaw,
pitch, roll in rad) and take the commanded force on `/phantom/force_feedback` (omni_msgs/OmniFeedback:
force, N).  A measured wrench (a force sensor) is any geometry_msgs/WrenchStamped topic instead.  XDF
defaults are the channel labels of aclab's own LSL outlet (backend/lsl), so LabRecorder files of aclab
trials import as they are; CSV defaults are the columns `t, x, y, fx, fy`.

Axes: `axes` names, for aclab's x, y and z, the source axis (with a sign) and `offset_m` is added after
scaling, so a rig's frame can be put on the task plane (the drivers' y points away from the user, z up).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Axis = Literal["x", "-x", "y", "-y", "z", "-z"]
LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
FORCE = {"N": 1.0, "mN": 1e-3}
TIME = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
Label = Field(min_length=1, max_length=200)


class RigMapping(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    format: Literal["bag", "xdf", "csv"]
    # ROS bags: topics, and the field of each message holding the vector (empty: by the message type)
    pose_topic: str = Field("/phantom/pose", min_length=1, max_length=200)
    force_topic: str = Field("/phantom/force_feedback", min_length=1, max_length=200)
    joint_topic: str | None = Field("/phantom/joint_states", max_length=200)
    joint_names: list[str] = Field(["waist", "shoulder", "elbow"], min_length=3, max_length=3)
    pose_field: str = Field("", max_length=100, description="e.g. pose.position (PoseStamped's default)")
    force_field: str = Field("", max_length=100, description="e.g. wrench.force (WrenchStamped's default)")
    # XDF: streams by name, channels by label
    position_stream: str = Field("aclab-samples", min_length=1, max_length=200)
    force_stream: str = Field("aclab-samples", min_length=1, max_length=200)
    position_channels: list[str] = Field(["x", "y", "z"], min_length=2, max_length=3)
    force_channels: list[str] = Field(["fx", "fy", "fz"], min_length=2, max_length=3)
    # CSV: column names
    time_column: str = Field("t", min_length=1, max_length=200)
    position_columns: list[str] = Field(["x", "y"], min_length=2, max_length=3)
    force_columns: list[str] = Field(["fx", "fy"], min_length=2, max_length=3)
    time_unit: Literal["s", "ms", "us", "ns"] = "s"
    # every format
    position_unit: Literal["m", "cm", "mm"] = "m"
    force_unit: Literal["N", "mN"] = "N"
    axes: list[Axis] = Field(["x", "y", "z"], min_length=3, max_length=3, description="source axis of aclab x, y, z")
    offset_m: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3)
    max_gap_s: float = Field(0.05, gt=0.0, le=1.0, description="longest gap between two samples of a stream")
    started_at: str | None = Field(None, max_length=64, description="CSV: when the recording started (ISO 8601)")


def default_mapping(fmt: str) -> dict:
    return RigMapping.model_validate({"format": fmt}).model_dump()  # (the other fields' defaults)
