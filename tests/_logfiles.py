"""Writers of real log files for the tests: ROS 2 bags (sqlite3, MCAP) and ROS 1 bags with
rosbags, bare MCAP with mcap-ros2, PX4 ULog built per the ULog specification (pyulog reads
but cannot write), CSV/NPZ with pandas/numpy."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

JOINT_STATE_DEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def _stamp(t: float) -> tuple[int, int]:
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def write_rosbag2(path: Path, t: np.ndarray, names: list[str], position: np.ndarray,
                  effort: np.ndarray, storage: str = "sqlite3",
                  velocity: np.ndarray | None = None) -> Path:
    """A ROS 2 bag of ``sensor_msgs/msg/JointState`` on ``/joint_states``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    js, hdr, tm = (ts.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    vel = np.zeros_like(position) if velocity is None else velocity
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection("/joint_states", js.__msgtype__, typestore=ts)
        for k in range(t.size):
            sec, nsec = _stamp(t[k])
            msg = js(header=hdr(stamp=tm(sec=sec, nanosec=nsec), frame_id=""), name=names,
                     position=position[k].copy(), velocity=vel[k].copy(),
                     effort=effort[k].copy())
            w.write(conn, sec * 1_000_000_000 + nsec + 20_000,
                    ts.serialize_cdr(msg, js.__msgtype__))
    return path


def write_rosbag1(path: Path, t: np.ndarray, names: list[str], position: np.ndarray,
                  effort: np.ndarray) -> Path:
    """A ROS 1 bag of ``sensor_msgs/JointState`` on ``/joint_states``."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    js, hdr, tm = (ts.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))
    with Writer(path) as w:
        conn = w.add_connection("/joint_states", js.__msgtype__, typestore=ts)
        for k in range(t.size):
            sec, nsec = _stamp(t[k])
            msg = js(header=hdr(seq=k, stamp=tm(sec=sec, nanosec=nsec), frame_id=""),
                     name=names, position=position[k].copy(),
                     velocity=np.zeros(len(names)), effort=effort[k].copy())
            w.write(conn, sec * 1_000_000_000 + nsec, ts.serialize_ros1(msg, js.__msgtype__))
    return path


def write_mcap(path: Path, t: np.ndarray, names: list[str], position: np.ndarray,
               effort: np.ndarray) -> Path:
    """A bare MCAP file of ROS 2 ``sensor_msgs/msg/JointState`` (mcap-ros2 writer)."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for k in range(t.size):
            sec, nsec = _stamp(t[k])
            ns = sec * 1_000_000_000 + nsec
            w.write_message("/joint_states", schema, {
                "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": ""},
                "name": names, "position": [float(x) for x in position[k]],
                "velocity": [0.0] * len(names), "effort": [float(x) for x in effort[k]]},
                log_time=ns, publish_time=ns)
        w.finish()
    return path


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path: Path, t_us: np.ndarray, fields: dict[str, np.ndarray],
               name: str = "actuator_state") -> Path:
    """A ULog file (version 1, the PX4 specification): header, flag bits, one format
    (``uint64_t timestamp`` then float64 fields), an info message, one subscription and one
    data message per sample."""
    keys = list(fields)
    fmt = f"{name}:uint64_t timestamp;" + "".join(f"double {k};" for k in keys)
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", int(t_us[0])))
    out += _ulog_msg(b"B", bytes(8) + bytes(8) + bytes(24))  # flag bits: none set
    out += _ulog_msg(b"F", fmt.encode())
    key = b"char[6] sys_ty"
    out += _ulog_msg(b"I", bytes([len(key)]) + key + b"rfpt  ")
    out += _ulog_msg(b"A", struct.pack("<BH", 0, 1) + name.encode())
    for i in range(t_us.size):
        data = struct.pack("<Q", int(t_us[i])) + b"".join(
            struct.pack("<d", float(fields[k][i])) for k in keys)
        out += _ulog_msg(b"D", struct.pack("<H", 1) + data)
    Path(path).write_bytes(bytes(out))
    return path
