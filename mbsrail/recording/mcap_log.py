"""The run log ``run.mcap``: a chunked, zstd-compressed MCAP file written in bulk, and its reader.

Writer
    Schemas, channels, the resolved scene (attachment ``scene.yaml``) and the run's provenance
    (metadata ``run``) are written before the first chunk, so even a file whose writer was killed
    says what it holds. Messages are written chunk by chunk: all messages of one sample form a
    row of fixed byte length (see :mod:`.schema`), a chunk's rows are filled by a handful of numpy
    scatter operations, compressed and appended, and the file is flushed after every chunk. A
    writer killed with SIGKILL therefore loses only the samples not yet in a chunk (at most one
    chunk, ``chunk_size`` bytes uncompressed). :meth:`McapLogWriter.finish` writes the summary
    (``summary.json`` attachment, metadata ``result``), the summary section and the footer.

    Non-message records are serialized with :mod:`mcap.records` (the ``mcap`` package); only the
    Message and MessageIndex records, the hot path, are built here.

Reader
    :func:`read_log` reads the file front to back (no summary needed) and decodes every message
    with protobuf classes built from the file's own schemas. On a truncated file it keeps every
    complete chunk and reports what was lost (:class:`Salvage`).
"""
from __future__ import annotations

import json
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from mbsrail.recording import schema as S
from mbsrail.scene.yamlio import load_text

MAGIC = b"\x89MCAP0\r\n"
PROFILE = ""
LIBRARY = "mbsrail-mcap-bulk"
DEFAULT_CHUNK_SIZE = 128 * 1024  # uncompressed bytes per chunk: the most a SIGKILL can lose
MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, record length, channel id, sequence, log/publish time

_U8 = np.dtype(np.uint8)


@dataclass
class _RowLayout:
    """The byte layout of one sample: every channel's Message record back to back."""

    template: np.ndarray  # (W,) uint8
    time_cols: np.ndarray  # byte columns of all log/publish times, 8 per slot
    double_cols: np.ndarray  # byte columns of all double slots, 8 per slot
    double_keys: list  # key of each double slot
    varint_cols: np.ndarray  # byte columns of the 5-byte varints
    varint_keys: list
    message_offsets: dict[int, int]  # channel id -> offset of its record in the row

    @property
    def width(self) -> int:
        return int(self.template.size)


def _row_layout(messages: list[tuple[int, S.FixedMessage]]) -> _RowLayout:
    tpl = bytearray()
    time_slots, doubles, varints, offsets = [], [], [], {}
    for channel_id, msg in messages:
        offsets[channel_id] = len(tpl)
        data_len = len(msg.template)
        tpl += struct.pack("<BQHIQQ", Opcode.MESSAGE, MESSAGE_HEADER - 9 + data_len, channel_id, 0, 0, 0)
        time_slots += [len(tpl) - 16, len(tpl) - 8]
        base = len(tpl)
        tpl += msg.template
        doubles += [(base + o, k) for o, k in msg.doubles]
        varints += [(base + o, k) for o, k in msg.varints]

    def cols(starts: list[int], size: int) -> np.ndarray:
        return (np.asarray(starts, dtype=np.intp)[:, None] + np.arange(size)).ravel()

    return _RowLayout(
        template=np.frombuffer(bytes(tpl), dtype=_U8),
        time_cols=cols(time_slots, 8),
        double_cols=cols([o for o, _ in doubles], 8),
        double_keys=[k for _, k in doubles],
        varint_cols=cols([o for o, _ in varints], S.VARINT_BYTES),
        varint_keys=[k for _, k in varints],
        message_offsets=offsets,
    )


class McapLogWriter:
    """Bulk MCAP writer for the run log. ``write(t_ns, values)`` takes int64 times [ns] and a dict
    key -> (n,) float array holding every key of the layout (channel names, and (body, 'tx') ...
    for the poses)."""

    def __init__(self, path: Path | str, channels: list[str], *, units: dict[str, str] | None = None,
                 metadata: dict[str, dict[str, str]] | None = None,
                 attachments: list[tuple[str, str, bytes]] | None = None,
                 poses: bool = True, chunk_size: int = DEFAULT_CHUNK_SIZE, level: int = -3,
                 bodies: tuple[str, ...] = S.BODIES, track_frame: bool = False) -> None:
        self.path = Path(path)
        self._f = open(self.path, "wb")
        self._rb = RecordBuilder()
        self._zstd = zstandard.ZstdCompressor(level=level)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._t0: int | None = None
        self._t1 = 0
        self._pending: list[np.ndarray] = []  # encoded rows not yet in a chunk
        self._pending_t: list[np.ndarray] = []
        self.closed = False
        units = units or {}

        self._f.write(MAGIC)
        Header(profile=PROFILE, library=LIBRARY).write(self._rb)
        self._flush_records()
        messages: list[tuple[int, S.FixedMessage]] = []
        if poses:
            sid = self._add_schema(S.POSE_SCHEMA, S.descriptor_set(S.foxglove_files()))
            meta = {"frame": S.VEHICLE_FRAME, "bodies": ",".join(bodies)}
            if track_frame:  # a curved route: the frame 'vehicle' moves in the frame 'track'
                meta["track_frame"] = S.TRACK_FRAME
            cid = self._add_channel(S.POSE_TOPIC, sid, meta)
            messages.append((cid, S.pose_message(bodies, track_frame=track_frame)))
        self.topics = S.scalar_topics(channels)
        for topic in self.topics:
            sid = self._add_schema(topic.type_name, S.descriptor_set([S.scalar_file(topic)]))
            meta = {"channels": json.dumps(dict(zip(topic.fields, topic.channels))),
                    "units": json.dumps({f: units.get(c, "") for f, c in zip(topic.fields, topic.channels)})}
            cid = self._add_channel(topic.topic, sid, meta)
            messages.append((cid, S.scalar_message(topic)))
        self._layout = _row_layout(messages)
        self.rows_per_chunk = max(1, chunk_size // self._layout.width)
        for name, fields in (metadata or {}).items():
            self.add_metadata(name, fields)
        for name, media_type, data in attachments or []:
            self.add_attachment(name, media_type, data)
        self._f.flush()

    # -- records outside chunks --------------------------------------------------------------

    def _flush_records(self) -> None:
        self._f.write(self._rb.end())

    def _add_schema(self, name: str, data: bytes) -> int:
        s = Schema(id=len(self._schemas) + 1, name=name, encoding="protobuf", data=data)
        self._schemas.append(s)
        s.write(self._rb)
        self._flush_records()
        return s.id

    def _add_channel(self, topic: str, schema_id: int, metadata: dict[str, str]) -> int:
        c = Channel(id=len(self._channels) + 1, topic=topic, message_encoding="protobuf", schema_id=schema_id,
                    metadata=metadata)
        self._channels.append(c)
        self._counts[c.id] = 0
        c.write(self._rb)
        self._flush_records()
        return c.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._f.tell()
        Metadata(name=name, metadata={str(k): str(v) for k, v in data.items()}).write(self._rb)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._rb.count, name=name))
        self._flush_records()

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        offset = self._f.tell()
        now = time.time_ns()
        Attachment(create_time=now, log_time=self._t1, name=name, media_type=media_type, data=data).write(self._rb)
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=self._rb.count, log_time=self._t1, create_time=now, data_size=len(data),
            name=name, media_type=media_type))
        self._flush_records()
        self._f.flush()

    # -- messages ----------------------------------------------------------------------------

    @property
    def double_keys(self) -> list:
        """The key of every double slot of a row, in order (the columns :meth:`write` takes)."""
        return self._layout.double_keys

    def encode(self, t_ns: np.ndarray, values: dict | np.ndarray) -> np.ndarray:
        """(n, W) uint8: the Message records of n samples. ``values``: a dict key -> (n,) array,
        or an (n, len(double_keys)) matrix already in :attr:`double_keys` order (faster)."""
        lay = self._layout
        n = t_ns.size
        rows = np.empty((n, lay.width), dtype=_U8)
        rows[:] = lay.template
        t8 = np.ascontiguousarray(t_ns, dtype="<u8").view(_U8).reshape(n, 8)
        rows[:, lay.time_cols] = np.tile(t8, lay.time_cols.size // 8)
        if isinstance(values, np.ndarray):
            vals = np.ascontiguousarray(values, dtype="<f8")
        else:
            vals = np.column_stack([values[key] for key in lay.double_keys]).astype("<f8", copy=False)
        rows[:, lay.double_cols] = vals.view(_U8).reshape(n, -1)
        if lay.varint_keys:
            sec, nsec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
            v = {"sec": S.padded_varints(sec), "nsec": S.padded_varints(nsec)}
            rows[:, lay.varint_cols] = np.concatenate([v[k] for k in lay.varint_keys], axis=1)
        return rows

    def write(self, t_ns: np.ndarray, values: dict | np.ndarray) -> None:
        if self.closed or t_ns.size == 0:
            return
        t_ns = np.asarray(t_ns, dtype=np.int64)
        self._pending.append(self.encode(t_ns, values))
        self._pending_t.append(t_ns)
        if sum(p.shape[0] for p in self._pending) >= self.rows_per_chunk:
            self._write_chunks(final=False)

    def _write_chunks(self, final: bool) -> None:
        if not self._pending:
            return
        rows = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        ts = np.concatenate(self._pending_t) if len(self._pending_t) > 1 else self._pending_t[0]
        k = self.rows_per_chunk
        n_full = rows.shape[0] // k * k if not final else rows.shape[0]
        for a in range(0, n_full, k):
            self._write_chunk(rows[a:a + k], ts[a:a + k])
        self._pending = [rows[n_full:]] if n_full < rows.shape[0] else []
        self._pending_t = [ts[n_full:]] if n_full < rows.shape[0] else []
        self._f.flush()

    def _write_chunk(self, rows: np.ndarray, ts: np.ndarray) -> None:
        n, width = rows.shape
        raw = rows.tobytes()
        compressed = self._zstd.compress(raw)
        t0, t1 = int(ts.min()), int(ts.max())
        self._t0 = t0 if self._t0 is None else min(self._t0, t0)
        self._t1 = max(self._t1, t1)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=t0, message_end_time=t1,
                      uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw))
        start = self._f.tell()
        chunk.write(self._rb)
        chunk_length = self._rb.count
        self._flush_records()
        # one MessageIndex record per channel: (log_time, offset in the chunk's records) pairs
        index_start = self._f.tell()
        offsets, parts = {}, []
        entries = np.empty((n, 2), dtype="<u8")
        entries[:, 0] = ts
        base = np.arange(n, dtype=np.uint64) * np.uint64(width)
        pos = index_start
        for cid, off in self._layout.message_offsets.items():
            entries[:, 1] = base + np.uint64(off)
            body = entries.tobytes()
            rec = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(body), cid, len(body)) + body
            offsets[cid] = pos
            pos += len(rec)
            parts.append(rec)
            self._counts[cid] += n
        self._f.write(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=start, chunk_length=chunk_length,
            message_index_offsets=offsets, message_index_length=pos - index_start, compression="zstd",
            compressed_size=len(compressed), uncompressed_size=len(raw)))

    # -- end ---------------------------------------------------------------------------------

    def finish(self, metadata: dict[str, dict[str, str]] | None = None,
               attachments: list[tuple[str, str, bytes]] | None = None) -> None:
        """Write what is pending, the closing records, the summary section and the footer."""
        if self.closed:
            return
        self._write_chunks(final=True)
        for name, media_type, data in attachments or []:
            self.add_attachment(name, media_type, data)
        for name, fields in (metadata or {}).items():
            self.add_metadata(name, fields)
        DataEnd(data_section_crc=0).write(self._rb)
        self._flush_records()
        summary_start = self._f.tell()
        sb = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: int, records) -> None:
            if not records:
                return
            g0 = sb.count
            for r in records:
                r.write(sb)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g0, group_length=sb.count - g0))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        stats = Statistics(
            message_count=sum(self._counts.values()), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._t0 or 0, message_end_time=self._t1, channel_message_counts=dict(self._counts))
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + sb.count
        for g in groups:
            g.write(sb)
        data = sb.end()
        crc = zlib.crc32(data)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._f.write(data)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(self._rb)
        self._flush_records()
        self._f.write(MAGIC)
        self._f.close()
        self.closed = True

    def abandon(self) -> None:
        """Close the file without finishing it (what a crash leaves, minus the open chunk)."""
        if not self.closed:
            self.closed = True
            try:
                self._f.close()
            except OSError:  # the disk that failed the write may fail the close's flush too
                pass


# ------------------------------------------------------------------------------------------------
# reading


@dataclass
class Salvage:
    complete: bool  # footer read: the writer finished the file
    error: str = ""  # why reading stopped early
    bytes_total: int = 0
    bytes_unread: int = 0  # the incomplete tail that was dropped
    chunks: int = 0

    def describe(self, log: LogData) -> str:
        if self.complete:
            return f"complete log: {log.t.size} samples, {self.chunks} chunks"
        n, t_end = log.t.size, (float(log.t[-1]) if log.t.size else 0.0)
        text = (f"the writer did not finish this file ({self.error}). Recovered {n} samples "
                f"(t = 0 .. {t_end:.2f} s) from {self.chunks} complete chunks; lost: the samples after "
                f"t = {t_end:.2f} s that were not yet in a written chunk (at most one chunk)")
        if self.bytes_unread:
            text += f", {self.bytes_unread} bytes of an incomplete record at the end"
        dur = (log.scene or {}).get("simulation", {}).get("duration")
        if dur is not None:
            text += f"; the scene was to run {dur:g} s"
        if log.summary is None:
            text += "; there is no run summary"
        return text + "."


@dataclass
class LogData:
    t: np.ndarray  # (n,) s
    channels: dict[str, np.ndarray]  # channel name -> (n,)
    poses: dict[tuple[str, str], np.ndarray]  # (body, 'tx'..'qw') -> (n,), from /tf
    scene: dict | None  # the resolved scene (attachment scene.yaml)
    summary: dict | None  # attachment summary.json (None when the writer was killed)
    metadata: dict[str, dict[str, str]]
    units: dict[str, str]
    salvage: Salvage
    topics: dict[str, str] = field(default_factory=dict)  # topic -> schema name


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic bytes."""


def check_magic(path: Path | str) -> None:
    """Raise :class:`NotMcapError` unless ``path`` starts with the MCAP magic (a log cut before
    its first 8 bytes holds nothing to salvage either)."""
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        what = "it is empty" if not head else f"it starts with {head[:8]!r}"
        raise NotMcapError(f"not an MCAP file ({what}; an MCAP file starts with {MAGIC!r})")


def read_log(path: Path | str) -> LogData:
    """Read a run log front to back, salvaging a truncated file."""
    from mcap.stream_reader import StreamReader  # lazy: mcap.stream_reader 90 ms at import (tools/import_costs.py)

    path = Path(path)
    check_magic(path)
    size = path.stat().st_size
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    raw: dict[int, list[tuple[int, bytes]]] = {}
    attachments: dict[str, bytes] = {}
    metadata: dict[str, dict[str, str]] = {}
    salvage = Salvage(complete=False, bytes_total=size)

    def take(r) -> None:  # the records that may stand inside or outside a chunk
        if isinstance(r, Message):
            raw.setdefault(r.channel_id, []).append((r.log_time, r.data))
        elif isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            channels[r.id] = r

    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True)
        good = 0
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    from mcap.stream_reader import breakup_chunk  # lazy: 90 ms (tools/import_costs.py)

                    inner = breakup_chunk(rec, validate_crc=True)
                    salvage.chunks += 1
                    for r in inner:
                        take(r)
                elif isinstance(rec, (Message, Schema, Channel)):
                    take(rec)
                elif isinstance(rec, Attachment):
                    attachments[rec.name] = rec.data
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Footer):
                    salvage.complete = True
                good = f.tell()
        except Exception as exc:  # a truncated tail: keep what was complete
            salvage.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        salvage.bytes_unread = 0 if salvage.complete else max(0, size - good)
    if not salvage.complete and not salvage.error:
        salvage.error = "no footer"

    # protobuf's generated classes get FromString and DESCRIPTOR at run time
    classes: dict[str, Any] = S.message_classes({s.name: s.data for s in schemas.values() if s.encoding == "protobuf"})
    out: dict[str, np.ndarray] = {}
    poses: dict[tuple[str, str], np.ndarray] = {}
    units: dict[str, str] = {}
    topics: dict[str, str] = {}
    times: list[np.ndarray] = []
    for cid, msgs in raw.items():
        ch = channels[cid]
        sch = schemas[ch.schema_id]
        topics[ch.topic] = sch.name
        cls = classes[sch.name]
        msgs.sort(key=lambda m: m[0])
        times.append(np.array([m[0] for m in msgs], dtype=np.int64))
        decoded = [cls.FromString(m[1]) for m in msgs]
        if sch.name == S.POSE_SCHEMA:
            for i, d in enumerate(decoded):
                for tr in d.transforms:
                    key = tr.child_frame_id
                    for k, v in zip(S.POSE_KEYS, (tr.translation.x, tr.translation.y, tr.translation.z,
                                                  tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w)):
                        poses.setdefault((key, k), np.empty(len(decoded)))[i] = v
            continue
        names = json.loads(ch.metadata.get("channels", "{}"))
        ch_units = json.loads(ch.metadata.get("units", "{}"))
        fields = [f.name for f in cls.DESCRIPTOR.fields]
        arr = np.array([[getattr(d, name) for name in fields] for d in decoded], dtype=np.float64).reshape(-1, len(fields))
        for j, name in enumerate(fields):
            channel = names.get(name, f"{ch.topic.strip('/')}/{name}")
            out[channel] = arr[:, j]
            units[channel] = ch_units.get(name, "")
    n = min((x.size for x in times), default=0)
    t = (times[0][:n] / 1e9) if times else np.zeros(0)
    out = {k: v[:n] for k, v in out.items()}
    poses = {k: v[:n] for k, v in poses.items()}
    scene = None
    if "scene.yaml" in attachments:  # bounded like a scene file: a crafted log must not hang replay

        att = attachments["scene.yaml"]
        scene = load_text(att.decode() if isinstance(att, bytes) else att, "the log's scene.yaml attachment")
    summary = json.loads(attachments["summary.json"]) if "summary.json" in attachments else None
    return LogData(t=t, channels=out, poses=poses, scene=scene, summary=summary, metadata=metadata, units=units,
                   salvage=salvage, topics=topics)
