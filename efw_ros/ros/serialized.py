"""Pre-serialised messages: serialise a template once, then per sample write the fields that change
straight into a copy of its CDR bytes and publish the bytes (``Publisher.publish(bytes)`` is
``publish_raw`` in Jazzy: no Python-to-C conversion, no serialisation).

``MessageTemplate(build, arrays)`` serialises ``build(0, **zeros)`` with
``rclpy.serialization.serialize_message`` and finds where each changing field lies by
serialising it again twice with that field set to a probe of known, distinct bytes (two
stamps; arrays of pseudo-random finite values): the field is where each serialisation holds its
probe's bytes, found once and at the same offset in both, in messages of the same length, or
the template refuses (a field of variable size, a layout that moves). (Comparing with the base
message byte by byte would not do: the CDR padding bytes between fields, at most 7 in a row, are
whatever the serialiser's memory held, so they differ from one serialisation to the next;
readers skip them. A probe is at least 8 bytes long, so it cannot hide in padding.) The fixed
parts (frame_id, names, layout, sizes) stay as serialised. A field is then a numpy view into the buffer (``fields[name]``, aligned as CDR
aligns it), and ``stamp(t_ns)`` writes the header stamp.

``serialize_message`` appends alignment padding after a trailing empty sequence of 8-byte
elements (JointState's empty ``effort``), which rmw does not put on the wire and ``rosbags``
rejects (``CDR message size mismatch``): the template drops those trailing zero bytes (the
shortest length that still deserialises to the same message), so it publishes exactly what
publishing the message object would. ``test_serialized.py`` checks every template against a
message built the normal way (``efw_ros.ros.messages``): deserialised field by field, the bytes a
raw subscriber receives, and rosbags' reader.

Templates: ``point_cloud_template`` (``wing/points``), ``joint_state_template``
(``wing/modal_state``, ``joint_states``), ``wrench_template`` (``wing/hinge_wrench``),
``marker_template`` (``wing/mesh``), ``segment_template`` (``servo/segment``, no header).
"""
from __future__ import annotations

from typing import Callable, Dict, Sequence, Tuple

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from ..core.errors import InputError
from ..core.scenario import NS_PER_S
from ..interfaces.wire import POINT_FIELD_NAMES, SEGMENT_FIELDS
from .messages import joint_state, point_cloud, segment_message, triangle_marker, wrench_stamped

#: two probe stamps [ns]: sec and nanosec with eight distinct bytes each (nanosec < 1e9)
STAMP_PROBES = (0x1A2B3C4D * NS_PER_S + 0x2C3D4E5F, 0x35465768 * NS_PER_S + 0x1B2C3D4E)
_MAX_TRAILING_PAD = 7
_LEAD = 4                               # CDR aligns to the payload after the 4-byte encapsulation header


class MessageTemplate:
    """One message type with fixed layout, serialised once; per sample: ``stamp(t_ns)``, write the
    arrays into ``fields[name]``, publish ``bytes()``.

    ``build(t_ns, **arrays)`` makes the message the normal way; ``arrays`` maps each changing
    field's keyword to its (dtype, shape) as it lies in the CDR bytes (e.g. ('<f8', (n, 3)) for
    n geometry_msgs/Point). ``stamped`` False: a message without a header (no ``stamp``)."""

    def __init__(self, build: Callable[..., object], arrays: Dict[str, Tuple[str, tuple]], stamped: bool = True):
        self.msg_type = None
        zeros = {k: np.zeros(shape, dtype=dt) for k, (dt, shape) in arrays.items()}
        base_msg = build(0, **zeros)
        self.msg_type = type(base_msg)
        base = serialize_message(base_msg)
        size = _wire_size(base, base_msg)
        # the payload starts 4 bytes into the backing array, so CDR's 8-byte alignment (relative
        # to the payload after its 4-byte header) is the memory's alignment
        self._backing = np.zeros(_LEAD + size, dtype=np.uint8)
        self.payload = self._backing[_LEAD:]
        self.payload[:] = np.frombuffer(base, dtype=np.uint8, count=size)
        self._stamp = None
        if stamped:
            probes = [(_stamp_bytes(t), build(t, **zeros)) for t in STAMP_PROBES]
            start = self._locate("stamp", len(base), probes)
            self._stamp = self.payload[start:start + 8].view("<u4")
        self.fields: Dict[str, np.ndarray] = {}
        rng = np.random.default_rng(20240607)
        for name, (dt, shape) in arrays.items():
            dtype = np.dtype(dt)
            probes = []
            for _ in range(2):
                v = rng.uniform(0.1, 0.9, shape).astype(dtype)
                probes.append((v.tobytes(), build(0, **dict(zeros, **{name: v}))))
            start = self._locate(name, len(base), probes)
            self.fields[name] = self.payload[start:start + v.nbytes].view(dtype).reshape(shape)

    def _locate(self, name: str, size: int, probes) -> int:
        """The offset at which each probe message (bytes of the field, message) holds its bytes:
        once, and the same for all probes."""
        offsets = set()
        for field_bytes, msg in probes:
            raw = serialize_message(msg)
            if len(field_bytes) < 8 or len(raw) != size:
                raise InputError(name, f"{self.msg_type.__name__}: a probe of {len(field_bytes)} bytes gave "
                                       f"{len(raw)} bytes instead of {size}: not a fixed-size field of 8 bytes or more")
            at = raw.find(field_bytes)
            if at < 0 or raw.find(field_bytes, at + 1) >= 0:
                raise InputError(name, f"{self.msg_type.__name__}: the field's bytes are not found once")
            offsets.add(at)
        if len(offsets) != 1 or max(offsets) + len(field_bytes) > self.payload.size:
            raise InputError(name, f"{self.msg_type.__name__}: the field moves ({sorted(offsets)})")
        return offsets.pop()

    def stamp(self, t_ns: int) -> None:
        """Write the header stamp (integer ns, ≥ 0)."""
        if self._stamp is None:
            raise InputError("stamp", f"{self.msg_type.__name__} has no header stamp")
        t = int(t_ns)
        self._stamp[0] = t // NS_PER_S
        self._stamp[1] = t % NS_PER_S

    def stamp_parts(self, sec: int, nanosec: int) -> None:
        """Write the header stamp as (sec, nanosec) = divmod(t_ns, 10⁹), computed once for
        several templates of one sample."""
        st = self._stamp
        st[0] = sec
        st[1] = nanosec

    def bytes(self) -> bytes:
        """The serialised message as it stands (a copy: the buffer can be reused at once)."""
        return self.payload.tobytes()

    def message(self):
        """The message deserialised (for checks; slow)."""
        return deserialize_message(self.bytes(), self.msg_type)


def _stamp_bytes(t_ns: int) -> bytes:
    """CDR (little-endian) bytes of builtin_interfaces/Time: int32 sec, uint32 nanosec."""
    return (t_ns // NS_PER_S).to_bytes(4, "little") + (t_ns % NS_PER_S).to_bytes(4, "little")


def _wire_size(raw: bytes, msg) -> int:
    """Length of ``raw`` without the trailing alignment padding ``serialize_message`` adds after an
    empty sequence of 8-byte elements: the shortest prefix that still deserialises to ``msg``."""
    size = len(raw)
    cls = type(msg)
    while size > len(raw) - _MAX_TRAILING_PAD:
        try:
            if deserialize_message(raw[:size - 1], cls) != msg:
                break
        except Exception:
            break
        size -= 1
    return size


# -- the efw_ros messages ----------------------------------------------------------------------
def point_cloud_template(frame_id: str, n_points: int) -> MessageTemplate:
    """``wing/points``: field ``points``, the (n, 4) float32 x, y, z, w (``messages.point_cloud``)."""
    def build(t_ns, points):
        return point_cloud(t_ns, frame_id, points[:, :3], points[:, 3])
    return MessageTemplate(build, {"points": ("<f4", (int(n_points), len(POINT_FIELD_NAMES)))})


def joint_state_template(names: Sequence[str], frame_id: str = "") -> MessageTemplate:
    """JointState (``messages.joint_state``) with fields ``position`` and ``velocity`` (n,) float64."""
    names = tuple(names)

    def build(t_ns, position, velocity):
        return joint_state(t_ns, names, position, velocity, frame_id=frame_id)
    n = len(names)
    return MessageTemplate(build, {"position": ("<f8", (n,)), "velocity": ("<f8", (n,))})


def wrench_template(frame_id: str) -> MessageTemplate:
    """``wing/hinge_wrench``: field ``wrench``, [F_x, F_y, F_z, M_x, M_y, M_z] float64
    (``messages.wrench_stamped``)."""
    def build(t_ns, wrench):
        return wrench_stamped(t_ns, frame_id, wrench)
    return MessageTemplate(build, {"wrench": ("<f8", (6,))})


def marker_template(frame_id: str, n_vertices: int, ns: str = "wing", marker_id: int = 0) -> MessageTemplate:
    """``wing/mesh``: fields ``points`` (n, 3) float64 and ``colors`` (n, 4) float32 RGBA of a
    TRIANGLE_LIST (``messages.triangle_marker``)."""
    def build(t_ns, points, colors):
        return triangle_marker(t_ns, frame_id, points, colors, ns=ns, marker_id=marker_id)
    n = int(n_vertices)
    return MessageTemplate(build, {"points": ("<f8", (n, 3)), "colors": ("<f4", (n, 4))})


def segment_template() -> MessageTemplate:
    """``servo/segment``: field ``data``, the segment's ``SEGMENT_FIELDS`` float64 values
    (``wire.segment_values``; ``messages.segment_message``); no header."""
    def build(t_ns, data):
        return segment_message(data)
    return MessageTemplate(build, {"data": ("<f8", (len(SEGMENT_FIELDS),))}, stamped=False)
