"""Protobuf schemas of the run log, built at run time (no protoc), and fixed-layout encoders.

Two kinds of messages go into the MCAP log:

- ``foxglove.FrameTransforms`` on topic ``/tf``: the poses of the 7 bodies relative to the frame
  ``vehicle`` that travels with the vehicle along the track centre line (rerun turns it into
  ``Transform3D`` with parent/child frames; Foxglove's 3D panel reads it too).
- one flat message per body (``/carbody``, ``/bogie1``, ..., ``/wheelset4``, ``/floor``) with one
  ``double`` field per channel: channel ``wheelset1/wheel2/Q`` is field ``wheel2_Q`` of the
  message on topic ``/wheelset1``.

Every message here has a *fixed* encoded length (all fields always written, doubles as fixed64,
the two timestamp integers as 5-byte varints), so a whole chunk of samples is encoded by a few
numpy assignments into a byte template instead of one protobuf object per sample.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

POSE_TOPIC = "/tf"
POSE_SCHEMA = "foxglove.FrameTransforms"
VEHICLE_FRAME = "vehicle"
TRACK_FRAME = "track"  # on a curved route: the frame 'vehicle' moves in it (mbsrail/recording/shapes.py)
BODIES = ("carbody", "bogie1", "bogie2", "wheelset1", "wheelset2", "wheelset3", "wheelset4")
POSE_KEYS = ("tx", "ty", "tz", "qx", "qy", "qz", "qw")
VARINT_BYTES = 5  # a 5-byte varint holds 0 .. 2^35 - 1: seconds of any run, nanos < 1e9

_F = descriptor_pb2.FieldDescriptorProto


# ------------------------------------------------------------------------------------------------
# topics of the scalar channels


@dataclass(frozen=True)
class ScalarTopic:
    topic: str  # "/wheelset1"
    type_name: str  # "mbsrail.Wheelset"
    fields: tuple[str, ...]  # protobuf field names, field number = index + 1
    channels: tuple[str, ...]  # the run's channel names, same order


def split_channel(channel: str) -> tuple[str, str]:
    """``'wheelset1/wheel2/Q'`` -> ``('wheelset1', 'wheel2_Q')``; ``'floor/front/a_y'`` ->
    ``('floor', 'front_a_y')``."""
    group, _, rest = channel.partition("/")
    return group, rest.replace("/", "_")


def scalar_topics(channels: list[str]) -> list[ScalarTopic]:
    """Group channel names into one flat message per body (order of first appearance)."""
    groups: dict[str, list[str]] = {}
    for ch in channels:
        groups.setdefault(split_channel(ch)[0], []).append(ch)
    topics: list[ScalarTopic] = []
    types: dict[str, tuple[str, ...]] = {}
    for group, chans in groups.items():
        fields = tuple(split_channel(c)[1] for c in chans)
        base = "".join(c for c in group if not c.isdigit()).capitalize() or "Channels"
        # bodies of one kind share a type (Bogie, Wheelset) when their fields agree
        type_name = base if types.get(base, fields) == fields else group.capitalize()
        types.setdefault(type_name, fields)
        topics.append(ScalarTopic(f"/{group}", f"mbsrail.{type_name}", fields, tuple(chans)))
    return topics


# ------------------------------------------------------------------------------------------------
# descriptors


def _message(name: str, fields: list[tuple[str, int, str | None]], repeated: tuple[str, ...] = ()):
    m = descriptor_pb2.DescriptorProto(name=name)
    for number, (fname, ftype, type_name) in enumerate(fields, start=1):
        f = m.field.add(name=fname, number=number, type=ftype)
        f.label = _F.LABEL_REPEATED if fname in repeated else _F.LABEL_OPTIONAL
        if type_name:
            f.type_name = type_name
    return m


def _file(name: str, package: str, messages, deps=()) -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(name=name, package=package, syntax="proto3")
    fd.dependency.extend(deps)
    fd.message_type.extend(messages)
    return fd


def foxglove_files() -> list[descriptor_pb2.FileDescriptorProto]:
    """The FileDescriptorProtos of foxglove.FrameTransforms and its dependencies (Foxglove's field
    numbers: FrameTransform{timestamp=1, parent_frame_id=2, child_frame_id=3, translation=4,
    rotation=5}, Vector3{x,y,z}, Quaternion{x,y,z,w})."""
    ts = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(ts)
    D, S, M = _F.TYPE_DOUBLE, _F.TYPE_STRING, _F.TYPE_MESSAGE
    vec = _file("foxglove/Vector3.proto", "foxglove", [_message("Vector3", [("x", D, None), ("y", D, None), ("z", D, None)])])
    quat = _file("foxglove/Quaternion.proto", "foxglove",
                 [_message("Quaternion", [("x", D, None), ("y", D, None), ("z", D, None), ("w", D, None)])])
    ft = _file("foxglove/FrameTransform.proto", "foxglove", [_message("FrameTransform", [
        ("timestamp", M, ".google.protobuf.Timestamp"), ("parent_frame_id", S, None), ("child_frame_id", S, None),
        ("translation", M, ".foxglove.Vector3"), ("rotation", M, ".foxglove.Quaternion")])],
        deps=[ts.name, vec.name, quat.name])
    fts = _file("foxglove/FrameTransforms.proto", "foxglove",
                [_message("FrameTransforms", [("transforms", M, ".foxglove.FrameTransform")], repeated=("transforms",))],
                deps=[ft.name])
    return [ts, vec, quat, ft, fts]


def scalar_file(topic: ScalarTopic) -> descriptor_pb2.FileDescriptorProto:
    name = topic.type_name.split(".", 1)[1]
    return _file(f"mbsrail/{name}.proto", "mbsrail", [_message(name, [(f, _F.TYPE_DOUBLE, None) for f in topic.fields])])


def descriptor_set(files: list[descriptor_pb2.FileDescriptorProto]) -> bytes:
    """The MCAP schema data of a protobuf channel: a serialized FileDescriptorSet."""
    return descriptor_pb2.FileDescriptorSet(file=files).SerializeToString()


def message_classes(schemas: dict[str, bytes]) -> dict[str, type]:
    """Message classes from MCAP schema records (name -> FileDescriptorSet bytes), for reading."""
    pool = descriptor_pool.DescriptorPool()
    added: set[str] = set()
    out = {}
    for name, data in schemas.items():
        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
        for fd in fds.file:
            if fd.name not in added:
                pool.Add(fd)
                added.add(fd.name)
        out[name] = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    return out


# ------------------------------------------------------------------------------------------------
# fixed-layout encoding


@dataclass
class FixedMessage:
    """Encoded bytes with holes: ``doubles`` are 8-byte slots, ``varints`` 5-byte varint slots,
    each listed as (offset, key)."""

    template: bytearray = field(default_factory=bytearray)
    doubles: list[tuple[int, object]] = field(default_factory=list)
    varints: list[tuple[int, object]] = field(default_factory=list)

    def double(self, number: int, key) -> None:
        self.template += _tag(number, 1)
        self.doubles.append((len(self.template), key))
        self.template += bytes(8)

    def varint(self, number: int, key) -> None:
        self.template += _tag(number, 0)
        self.varints.append((len(self.template), key))
        self.template += bytes(VARINT_BYTES)

    def string(self, number: int, text: str) -> None:
        data = text.encode()
        self.template += _tag(number, 2) + _varint(len(data)) + data

    def sub(self, number: int, inner: FixedMessage) -> None:
        self.template += _tag(number, 2) + _varint(len(inner.template))
        base = len(self.template)
        self.template += inner.template
        self.doubles += [(base + o, k) for o, k in inner.doubles]
        self.varints += [(base + o, k) for o, k in inner.varints]


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        b = value & 0x7F
        value >>= 7
        if value:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _tag(number: int, wire_type: int) -> bytes:
    return _varint(number << 3 | wire_type)


def padded_varints(values: np.ndarray) -> np.ndarray:
    """(n,) non-negative ints -> (n, 5) uint8: the varint encoding padded to 5 bytes (a valid,
    non-minimal encoding every protobuf parser accepts)."""
    v = np.asarray(values, dtype=np.uint64)[:, None] >> (7 * np.arange(VARINT_BYTES, dtype=np.uint64))
    out = (v & np.uint64(0x7F)).astype(np.uint8)
    out[:, :-1] |= 0x80
    return out


def scalar_message(topic: ScalarTopic) -> FixedMessage:
    m = FixedMessage()
    for number, ch in enumerate(topic.channels, start=1):
        m.double(number, ch)
    return m


def pose_message(bodies: tuple[str, ...] = BODIES, parent: str = VEHICLE_FRAME, track_frame: bool = False) -> FixedMessage:
    """foxglove.FrameTransforms with one FrameTransform per body; keys (body, 'tx'..'qw') and
    'sec' / 'nsec' for the timestamp shared by all. ``track_frame``: first the pose of ``parent``
    in :data:`TRACK_FRAME` (keys (parent, 'tx'..'qw')), for a curved route."""
    m = FixedMessage()
    frames = [(TRACK_FRAME, parent)] if track_frame else []
    for frame_parent, body in frames + [(parent, b) for b in bodies]:
        ft, stamp, vec, quat = FixedMessage(), FixedMessage(), FixedMessage(), FixedMessage()
        stamp.varint(1, "sec")
        stamp.varint(2, "nsec")
        for number, k in enumerate(("tx", "ty", "tz"), start=1):
            vec.double(number, (body, k))
        for number, k in enumerate(("qx", "qy", "qz", "qw"), start=1):
            quat.double(number, (body, k))
        ft.sub(1, stamp)
        ft.string(2, frame_parent)
        ft.string(3, body)
        ft.sub(4, vec)
        ft.sub(5, quat)
        m.sub(1, ft)
    return m
