"""ROS 1 / ROS 2 bags through rosbags' AnyReader (pure Python): the tip pose, the force and the joint
states of a rig, by topic (rigs/mapping.py defaults: the Phantom Omni drivers' topics).

A ROS 1 `.bag` file is read as it is; a ROS 2 bag (a folder: metadata.yaml + .db3/.mcap) comes as a zip
of that folder (or the folder itself from the command line).  Message definitions come from the bag; a bag
without them is read with ROS 2 Humble's standard types plus omni_msgs/msg/OmniFeedback.  Times are the
messages' `header.stamp` (the driver's clock at the sample), else the bag's receive time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from backend.interchange.errors import InterchangeError
from backend.interchange.rigs.mapping import FORCE, LENGTH, RigMapping
from backend.interchange.rigs.resample import Stream

OMNI_FEEDBACK = "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 position\n"
VECTOR_FIELD = {  # where each message type keeps its vector, unless the mapping names a field
    "geometry_msgs/msg/PoseStamped": "pose.position",
    "geometry_msgs/msg/Pose": "position",
    "geometry_msgs/msg/PointStamped": "point",
    "geometry_msgs/msg/TransformStamped": "transform.translation",
    "geometry_msgs/msg/WrenchStamped": "wrench.force",
    "geometry_msgs/msg/Wrench": "force",
    "geometry_msgs/msg/Vector3Stamped": "vector",
    "omni_msgs/msg/OmniFeedback": "force",
    "phantom_omni/msg/OmniFeedback": "force",
}


def typestore():
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(OMNI_FEEDBACK, "omni_msgs/msg/OmniFeedback"))
    return store


def _field(msg, path: str):
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def _stamp(msg, t_bag: int, t_ref: int) -> float:
    """Seconds since `t_ref` (ns since 1970, the bag's start) — exact integers first, then one float."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return (int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec) - t_ref) * 1e-9
    return (int(t_bag) - t_ref) * 1e-9


def _messages(reader, conn, file: str, limit: int):
    """(index, message, time in s since the bag's start) of one topic, at most `limit` of them."""
    for k, (_, t_bag, raw) in enumerate(reader.messages(connections=[conn])):
        if k >= limit:
            raise InterchangeError(file, f"more than {limit} messages (the import's row limit)", f"topic {conn.topic}")
        msg = reader.deserialize(raw, conn.msgtype)
        yield k, msg, _stamp(msg, t_bag, reader.start_time)


def _vectors(reader, conn, path: str, scale: float, file: str, limit: int) -> Stream:
    name = f"topic {conn.topic}"
    t, v = [], []
    for k, msg, stamp in _messages(reader, conn, file, limit):
        try:
            vec = _field(msg, path)
            v.append((vec.x, vec.y, vec.z))
        except AttributeError:
            raise InterchangeError(file, f"{conn.msgtype} has no vector field {path!r}", name, k) from None
        t.append(stamp)
    return Stream(name, np.array(t, dtype=float), np.array(v, dtype=float).reshape(-1, 3) * scale)


def _joints(reader, conn, names: list[str], file: str, limit: int) -> Stream:
    name = f"topic {conn.topic}"
    t, q = [], []
    for k, msg, stamp in _messages(reader, conn, file, limit):
        have = list(msg.name)
        missing = [j for j in names if j not in have]
        if missing:
            raise InterchangeError(file, f"joint {missing[0]!r} not in the message (it has {have})", name, k)
        q.append([float(msg.position[have.index(j)]) for j in names])
        t.append(stamp)
    return Stream(name, np.array(t, dtype=float), np.array(q, dtype=float).reshape(-1, 3))


def _connection(reader, topic: str, file: str):
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise InterchangeError(file, f"no such topic in the bag (topics: {have})", f"topic {topic}")
    return conns[0]


def read_bag(path: Path, m: RigMapping, file: str, limit: int) -> dict:
    """{"position", "force", "joints" (or None): Stream, "epoch": their time 0 in s since 1970} of a bag."""
    try:
        with AnyReader([Path(path)], default_typestore=typestore()) as reader:
            pose = _connection(reader, m.pose_topic, file)
            force = _connection(reader, m.force_topic, file)
            out: dict[str, Any] = {
                "position": _vectors(
                    reader, pose, m.pose_field or VECTOR_FIELD.get(pose.msgtype, "position"),
                    LENGTH[m.position_unit], file, limit,
                ),
                "force": _vectors(
                    reader, force, m.force_field or VECTOR_FIELD.get(force.msgtype, "force"),
                    FORCE[m.force_unit], file, limit,
                ),
                "joints": None,
            }  # fmt: skip
            if m.joint_topic and any(c.topic == m.joint_topic for c in reader.connections):
                out["joints"] = _joints(reader, _connection(reader, m.joint_topic, file), m.joint_names, file, limit)
            out["epoch"] = reader.start_time * 1e-9  # the streams' times are seconds after this
            return out
    except InterchangeError:
        raise
    except Exception as exc:  # noqa: BLE001 — a third-party parser on an uploaded file: any failure is the file's
        raise InterchangeError(file, f"not a readable ROS bag ({type(exc).__name__}: {exc})") from None
