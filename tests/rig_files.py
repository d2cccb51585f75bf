"""Recordings as a real rig would write them, for the rig-import tests: ROS 1 and ROS 2 bags written with
rosbags' own writers, XDF files written by hand to the XDF 1.0 byte layout (below; pyxdf has no writer),
and CSV files.

XDF 1.0 (the format's specification, github.com/sccn/xdf, "Specifications"): the magic `XDF:`, then
chunks.  A chunk is [NumLengthBytes: 1 byte, 1|4|8][Length: that many bytes, little-endian: the bytes of
Tag and Content][Tag: uint16 LE][Content].  Tags: 1 FileHeader (UTF-8 XML), 2 StreamHeader, 3 Samples,
4 ClockOffset, 6 StreamFooter; the content of tags 2–6 starts with the StreamId (uint32 LE).  Samples:
[NumSampleBytes 1|4|8][NumSamples] then per sample [TimeStampBytes: 0 or 8][TimeStamp: float64 LE] and the
channel values (here float64 LE).  ClockOffset: [CollectionTime float64][OffsetValue float64]."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from backend.interchange.rigs.ros import OMNI_FEEDBACK

EPOCH_NS = 1_766_000_000 * 10**9  # a recording in December 2025 (ns since 1970): bag times are after it
EPOCH = EPOCH_NS * 1e-9


def _store(ros1: bool):
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(OMNI_FEEDBACK, "omni_msgs/msg/OmniFeedback"))
    return store


def _stamp(store, t: float):
    ns = EPOCH_NS + int(round(t * 1e9))  # exact integers, as a driver stamps them
    return store.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(store, t: float, seq: int):
    Header = store.types["std_msgs/msg/Header"]
    try:
        return Header(seq=seq, stamp=_stamp(store, t), frame_id="map")
    except TypeError:  # ROS 2 headers have no seq
        return Header(stamp=_stamp(store, t), frame_id="map")


def _pose(store, t, p, k):
    T = store.types
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    return T["geometry_msgs/msg/PoseStamped"](header=_header(store, t, k), pose=pose)


def _omni_feedback(store, t, f, k):
    T = store.types
    v = T["geometry_msgs/msg/Vector3"]
    return T["omni_msgs/msg/OmniFeedback"](force=v(x=f[0], y=f[1], z=f[2]), position=v(x=0.0, y=0.0, z=0.0))


def _wrench(store, t, f, k):
    T = store.types
    v = T["geometry_msgs/msg/Vector3"]
    w = T["geometry_msgs/msg/Wrench"](force=v(x=f[0], y=f[1], z=f[2]), torque=v(x=0.0, y=0.0, z=0.0))
    return T["geometry_msgs/msg/WrenchStamped"](header=_header(store, t, k), wrench=w)


def _joints(store, t, q, k):
    T = store.types
    names = ["waist", "shoulder", "elbow", "yaw", "pitch", "roll"]
    return T["sensor_msgs/msg/JointState"](
        header=_header(store, t, k),
        name=names,
        position=np.array([*q, 0.0, 0.0, 0.0]),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )


MAKERS = {"pose": _pose, "omni": _omni_feedback, "wrench": _wrench, "joints": _joints}
TYPES = {
    "pose": "geometry_msgs/msg/PoseStamped",
    "omni": "omni_msgs/msg/OmniFeedback",
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "joints": "sensor_msgs/msg/JointState",
}


def write_bag(path: Path, topics: dict[str, tuple[str, np.ndarray, np.ndarray]], ros1: bool = True) -> Path:
    """A bag with `topics` = {topic: (kind, times in s after EPOCH, values (n, 3))}; kind in MAKERS.  ROS 1:
    `path` is the .bag file; ROS 2: `path` is the bag folder (sqlite3 storage)."""
    store = _store(ros1)
    with Writer1(path) if ros1 else Writer2(path, version=9) as w:
        conns = {name: w.add_connection(name, TYPES[kind], typestore=store) for name, (kind, _, _) in topics.items()}
        events = sorted((float(t), name, k) for name, (_, ts, _) in topics.items() for k, t in enumerate(ts))
        for t, name, k in events:
            kind, ts, vals = topics[name]
            msg = MAKERS[kind](store, t, [float(v) for v in vals[k]], k)
            raw = store.serialize_ros1(msg, TYPES[kind]) if ros1 else store.serialize_cdr(msg, TYPES[kind])
            w.write(conns[name], EPOCH_NS + int(round(t * 1e9)), raw)
    return path


def _chunk(tag: int, content: bytes) -> bytes:
    return struct.pack("<BIH", 4, len(content) + 2, tag) + content


def _xml_header(name: str, labels: list[tuple[str, str]], srate: float) -> bytes:
    chans = "".join(f"<channel><label>{lab}</label><unit>{unit}</unit></channel>" for lab, unit in labels)
    return (
        f'<?xml version="1.0"?><info><name>{name}</name><type>Haptics</type><channel_count>{len(labels)}'
        f"</channel_count><nominal_srate>{srate:g}</nominal_srate><channel_format>double64</channel_format>"
        f"<created_at>0</created_at><desc><channels>{chans}</channels></desc></info>"
    ).encode()


def write_xdf(path: Path, streams: list[tuple[str, list[tuple[str, str]], np.ndarray, np.ndarray]]) -> Path:
    """An XDF file of `streams` = [(name, [(label, unit)], times (n,), values (n, channels))]."""
    out = bytearray(b"XDF:")
    out += _chunk(
        1, b'<?xml version="1.0"?><info><version>1.0</version><datetime>2025-12-17T19:33:20+00:00</datetime></info>'
    )
    for sid, (name, labels, t, v) in enumerate(streams, start=1):
        head = struct.pack("<I", sid)
        out += _chunk(2, head + _xml_header(name, labels, 1000.0))
        for lo in range(0, len(t), 500):
            block = bytearray(head + struct.pack("<BI", 4, len(t[lo : lo + 500])))
            for k in range(lo, min(lo + 500, len(t))):
                block += struct.pack("<Bd", 8, float(t[k])) + np.asarray(v[k], dtype="<f8").tobytes()
            out += _chunk(3, bytes(block))
        for when in (float(t[0]), float(t[-1])):
            out += _chunk(4, head + struct.pack("<dd", when, 0.0))
        out += _chunk(6, head + b'<?xml version="1.0"?><info></info>')
    path.write_bytes(bytes(out))
    return path


def write_csv(path: Path, header: list[str], rows: np.ndarray) -> Path:
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path
