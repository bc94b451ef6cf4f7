"""Reading a recorded run: a rosbag2 bag (mcap or sqlite3, written by ``efw record`` or by
``ros2 bag record``) through ``rosbags`` and the Jazzy typestore, the efw_ros topics decoded into
numpy arrays (``Recording``). No ROS import: the messages are decoded by
``efw_ros.interfaces.wire``, as the nodes decode them.

A bag of two wings (efw_pair.launch.py: /left_wing/..., /right_wing/...) holds the efw_ros topics
of several namespaces (``bag_namespaces``); ``read_bag(..., namespace=...)`` reads one of them.
``wing/mesh`` is not read (it is for viewers; its cloud is ``wing/points``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from ..core.errors import InputError
from ..interfaces.topics import (
    ANGLE_CMD,
    EFW_TOPICS,
    HINGE_WRENCH,
    JOINT_STATES,
    JOINT_TRAJECTORY,
    MESH,
    MODAL_STATE,
    POINTS,
    SEGMENT,
    SINE_CMD,
    efw_name,
    namespaced,
    topic_namespace,
)
from ..interfaces.wire import FLAP_JOINT, cloud_array, decode_segment, stamp_ns, wrench_array


@dataclass
class Recording:
    """The efw_ros content of a bag. Times are integer ns: ``*_t_ns`` the message stamps (the
    exact evaluation times of the nodes), ``*_recv_ns`` the bag's receive stamps."""

    path: Path
    storage: str
    counts: Dict[str, int]                     # every topic of the bag -> messages
    topic_names: Dict[str, str]                # efw name -> topic in the bag
    bag_start_ns: int = 0
    bag_end_ns: int = 0
    joint_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    gamma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gamma_dot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    segments: list = field(default_factory=list)             # [(recv_ns, ServoSegment)]
    points_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4), np.float32))
    points_frame: str = ""
    modal_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    eta: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    eta_dot: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    angle_cmds: list = field(default_factory=list)           # [(recv_ns, angle)]
    sine_cmds: list = field(default_factory=list)            # [(recv_ns, [amplitude, frequency_hz, offset])]
    wrench_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    wrench: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))   # [F_x, F_y, F_z, M_x, M_y, M_z]
    namespace: Optional[str] = None            # the namespace read (None: the only one)

    @property
    def n_nodes(self) -> int:
        return int(self.points.shape[1]) if self.points.ndim == 3 else 0

    @property
    def side(self) -> str:
        """'left' if the recorded wing lies along +y (its first cloud's span, |γ| < 90°), else 'right'."""
        if not self.points.shape[0]:
            return "right"
        return "left" if float(np.median(self.points[0, :, 1])) > 0 else "right"


def _find_topic(names: Sequence[str], efw_name: str, namespace: Optional[str] = None) -> Optional[str]:
    """The topic ``efw_name`` in ``namespace``; without one, '/name' if present, else the single
    topic ending in '/name' (a namespaced run)."""
    if namespace is not None:
        t = namespaced(namespace, efw_name)
        return t if t in names else None
    fq = "/" + efw_name
    if fq in names:
        return fq
    ends = [n for n in names if n.endswith(fq)]
    return ends[0] if len(ends) == 1 else None


def _open(path):
    p = Path(path)
    if p.name == "metadata.yaml":
        p = p.parent
    if not p.exists():
        raise InputError("bag", f"no such bag: {p}")
    if not (p / "metadata.yaml").is_file():
        raise InputError("bag", f"{p} is not a rosbag2 bag directory (no metadata.yaml)")
    typestore = get_typestore(Stores.ROS2_JAZZY)
    try:
        reader = AnyReader([p], default_typestore=typestore)
        reader.open()
    except Exception as exc:
        raise InputError("bag", f"cannot read {p}: {' '.join(str(exc).split())}") from None
    return p, reader


def namespaces_of(topics: Sequence[str]) -> list:
    """The namespaces ('/', '/left_wing', ...) of the efw_ros wing and servo outputs among
    ``topics``, sorted."""
    outputs = (JOINT_STATES, SEGMENT, POINTS, MODAL_STATE, HINGE_WRENCH)
    return sorted({topic_namespace(t) for t in topics if efw_name(t) in outputs})


def bag_namespaces(path) -> list:
    """The namespaces holding efw_ros node outputs in the bag at ``path`` (one per wing)."""
    p, reader = _open(path)
    try:
        return namespaces_of([c.topic for c in reader.connections])
    finally:
        reader.close()


def read_bag(path, joint_name: str = FLAP_JOINT, namespace: Optional[str] = None) -> Recording:
    """Read and decode the efw_ros topics of the bag at ``path`` (a rosbag2 directory, or its
    metadata.yaml), those in ``namespace`` if given (else the bag must hold one wing's). γ, γ̇ are
    the ``joint_states`` entries named ``joint_name`` (servo_node's ``joint_name`` parameter), or
    the only entry of a one-joint message. Bad input raises InputError('bag', ...)."""
    p, reader = _open(path)
    try:
        conns = list(reader.connections)
        names = sorted({c.topic for c in conns})
        counts = {t: 0 for t in names}
        for c in conns:
            counts[c.topic] += int(c.msgcount)
        spaces = namespaces_of(names)
        if namespace is None and len(spaces) > 1:
            raise InputError("bag", f"{p} holds the efw_ros topics of several namespaces {spaces}: "
                                    "choose one (efw analyze --namespace NS; without it, efw analyze reads each)")
        found = {}
        for efw in EFW_TOPICS:
            t = _find_topic(names, efw, namespace)
            if t is None:
                continue
            types = {c.msgtype for c in conns if c.topic == t}
            if types != {EFW_TOPICS[efw]}:
                raise InputError("bag", f"topic {t} has type {sorted(types)}, expected {EFW_TOPICS[efw]}")
            found[efw] = t
        if not found:
            where = "" if namespace is None else f" in namespace {namespace!r}"
            raise InputError("bag", f"{p} holds none of the efw_ros topics {list(EFW_TOPICS)}{where} (topics: {names})")
        storage = "mcap" if any(f.suffix == ".mcap" for f in p.iterdir()) else "sqlite3"
        rec = Recording(path=p, storage=storage, counts=counts, topic_names=found,
                        bag_start_ns=int(reader.start_time), bag_end_ns=int(reader.end_time), namespace=namespace)
        # recorded and counted, not decoded: the mesh (the clouds carry its points) and the
        # trajectory commands (the servo's segments carry what they made)
        by_topic = {v: k for k, v in found.items() if k not in (MESH, JOINT_TRAJECTORY)}
        wanted = [c for c in conns if c.topic in by_topic]
        joint, clouds, modal, wrenches = [], [], [], []
        frame = ""
        mode_names: Optional[list] = None
        for conn, t_recv, raw in reader.messages(connections=wanted):
            efw = by_topic[conn.topic]
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise InputError("bag", f"cannot decode a {conn.msgtype} message on {conn.topic}: {exc}") from None
            if efw == JOINT_STATES:
                names_j = list(msg.name)
                if joint_name in names_j or len(names_j) == 1:
                    i = names_j.index(joint_name) if joint_name in names_j else 0
                    joint.append((stamp_ns(msg.header.stamp), float(msg.position[i]),
                                  float(msg.velocity[i]) if len(msg.velocity) > i else math.nan))
            elif efw == SEGMENT:
                rec.segments.append((int(t_recv), decode_segment(msg)))
            elif efw == POINTS:
                clouds.append((stamp_ns(msg.header.stamp), cloud_array(msg).astype(np.float32)))
                frame = str(msg.header.frame_id)
            elif efw == MODAL_STATE:
                names_m = list(msg.name)
                if mode_names is None:
                    mode_names = names_m
                if names_m == mode_names:
                    modal.append((stamp_ns(msg.header.stamp), np.array(msg.position, float),
                                  np.array(msg.velocity, float)))
            elif efw == HINGE_WRENCH:
                wrenches.append((stamp_ns(msg.header.stamp), wrench_array(msg)))
            elif efw == ANGLE_CMD:
                rec.angle_cmds.append((int(t_recv), float(msg.data)))
            elif efw == SINE_CMD:
                rec.sine_cmds.append((int(t_recv), [float(v) for v in msg.data]))
    except InputError:
        raise
    except Exception as exc:
        raise InputError("bag", f"cannot read {p}: {' '.join(str(exc).split())}") from None
    finally:
        reader.close()
    if joint:
        joint.sort(key=lambda r: r[0])
        rec.joint_t_ns = np.array([r[0] for r in joint], np.int64)
        rec.gamma = np.array([r[1] for r in joint])
        rec.gamma_dot = np.array([r[2] for r in joint])
    if clouds:
        clouds.sort(key=lambda r: r[0])
        n = {c[1].shape[0] for c in clouds}
        if len(n) != 1:
            raise InputError("bag", f"{POINTS} changes its number of points during the run: {sorted(n)}")
        rec.points_t_ns = np.array([c[0] for c in clouds], np.int64)
        rec.points = np.stack([c[1] for c in clouds])
        rec.points_frame = frame
    if modal:
        modal.sort(key=lambda r: r[0])
        rec.modal_t_ns = np.array([m[0] for m in modal], np.int64)
        rec.eta = np.stack([m[1] for m in modal])
        rec.eta_dot = np.stack([m[2] for m in modal])
    if wrenches:
        wrenches.sort(key=lambda r: r[0])
        rec.wrench_t_ns = np.array([w[0] for w in wrenches], np.int64)
        rec.wrench = np.stack([w[1] for w in wrenches])
    rec.segments.sort(key=lambda s: (s[1].t0_ns, s[0]))
    return rec
