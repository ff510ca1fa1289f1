"""The one trial log format of MASC: an MCAP file per trial (see docs/log_format.md).

Written by the in-process runner and by the bus recorder alike, so that every trial, simulated or
human, is read back and scored by the same code (``masc.lab.metrics``).

Layout: one channel per key expression of ``schemas.TOPICS`` (the relative key, without the bus
namespace), message encoding ``json`` (the codec's payload, byte for byte), schema encoding
``jsonschema`` with the type's JSON Schema. ``publish_time`` is the publisher's header
``t_mono_ns``, ``log_time`` the time the message was received/logged, ``sequence`` the header's
``seq``. One metadata record ``trial`` holds the trial's configuration (pseudonymous only).

Crash safety: the file is written unchunked and flushed at least every ``FLUSH_INTERVAL_NS`` of
log time (and of wall time), so a crashed writer loses at most about two flush intervals. With
MCAP's default 1 MiB chunks a crash before ``finish()`` leaves nothing readable (measured, see the
reliability guide), hence ``use_chunking=False``.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Footer, MessageIndex, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from pydantic import ValidationError

import schemas
from schemas.codec import encode, json_schema_bytes

#: Version of this file layout; readers check the major number.
LOG_FORMAT_VERSION = "1.0"
#: Name of the metadata record holding the trial configuration.
TRIAL_METADATA = "trial"
#: Profile string written into the MCAP header.
PROFILE = "masc"
#: Flush at least this often (log time and wall time): a crash loses at most ~2 intervals (200 ms),
#: the data budget of the reliability guide.
FLUSH_INTERVAL_NS = 100_000_000
#: MCAP magic bytes that open and close a finished file.
_MAGIC = b"\x89MCAP0\r\n"

#: The keys a trial log's metadata may hold (an allow-list: a field that is not here, a name or a
#: birth date under any key, is refused). Participants appear only as pseudonymous
#: ``sub-<label>``; the identity key is kept elsewhere (the experimenter service's identity store).
METADATA_KEYS = frozenset(
    {
        "log_format_version",
        "trial_id",
        "config",
        "obstacles_s",
        "track_length_m",
        "participant",
        "study",
        "condition",
        "phase",
        "position",
        "attempt",
        "trial_index",
        "software_version",
    }
)
_PSEUDONYM = re.compile(r"^sub-[A-Za-z0-9]{1,32}$")
_EMAIL = re.compile(r"[^@\s]+@[^@\s]+\.[A-Za-z]{2,}")
#: free-text keys (labels of the study, not of a person): short, no spaces
_LABEL = re.compile(r"^[A-Za-z0-9_.:+-]{0,64}$")
_FREE = frozenset({"config", "obstacles_s", "track_length_m"})


class IdentifyingMetadataError(ValueError):
    """Metadata that could identify a participant (or that the log format does not know)."""


def check_metadata(metadata: dict[str, str]) -> None:
    """Refuse metadata that is not str -> str, a key the log format does not define, a
    participant that is not ``sub-<label>``, an e-mail address, or a label with spaces."""
    for k, v in metadata.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise TypeError(f"metadata must be str -> str, got {k!r}: {type(v).__name__}")
        if k not in METADATA_KEYS:
            raise IdentifyingMetadataError(
                f"metadata key {k!r} is not one of the log's keys {sorted(METADATA_KEYS)}"
            )
        if _EMAIL.search(v):
            raise IdentifyingMetadataError(f"metadata {k!r} holds an e-mail address")
        if k == "participant" and v and not _PSEUDONYM.match(v):
            raise IdentifyingMetadataError(f"participant must be 'sub-<label>', got {v!r}")
        if k not in _FREE and k != "participant" and not _LABEL.match(v):
            raise IdentifyingMetadataError(
                f"metadata {k!r} must be a short label (letters, digits, _.:+-), got {v[:40]!r}"
            )


def trial_metadata(
    config: schemas.TrialConfig,
    obstacles_s: Iterable[float],
    track_length_m: float,
    participant: str | None = None,
    extra: dict[str, str] | None = None,
) -> dict[str, str]:
    """The ``trial`` metadata record of docs/log_format.md built from a trial's configuration.

    ``obstacles_s`` and ``track_length_m`` are what ``masc.lab.metrics`` needs to find the
    obstacle-avoidance stage; they are JSON strings because MCAP metadata is str -> str.
    """
    md = {
        "trial_id": config.trial_id,
        "config": config.model_dump_json(),
        "obstacles_s": json.dumps([float(s) for s in obstacles_s]),
        "track_length_m": json.dumps(float(track_length_m)),
    }
    if participant is not None:
        md["participant"] = participant
    md.update(extra or {})
    return md


#: Chunk size of compressed logs (uncompressed bytes; about a second of a full trial's topics).
COMPRESSED_CHUNK_BYTES = 256 * 1024

#: A Message record's opcode, length and fixed fields (MCAP spec: channel id u16, sequence u32,
#: log time u64, publish time u64), little-endian; the payload follows.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = 2 + 4 + 8 + 8


class _ChunkedWriter(Writer):
    """``mcap.Writer`` (chunked) whose ``add_message`` appends the Message record to the open
    chunk in one ``struct`` call, with the same bookkeeping as the library's (statistics, the
    chunk's time range and message index) and the same bytes: the library builds the record
    field by field, a dozen calls a message. Everything else (chunks, compression, indexes,
    summary) is the library's own; tests/masc/runtime/test_mcaplog_format.py checks that a file
    written through it is byte for byte the library's."""

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        st = self._Writer__statistics  # type: ignore[attr-defined]
        if st.message_count == 0:
            st.message_start_time = log_time
        else:
            st.message_start_time = min(log_time, st.message_start_time)
        st.message_end_time = max(log_time, st.message_end_time)
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        cb = self._Writer__chunk_builder  # type: ignore[attr-defined]
        if cb.num_messages == 0:
            cb.message_start_time = log_time
        else:
            cb.message_start_time = min(cb.message_start_time, log_time)
        cb.message_end_time = max(cb.message_end_time, log_time)
        index = cb.message_indices.get(channel_id)
        if index is None:
            index = cb.message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        buf = cb.record_writer._buffer
        index.records.append((log_time, buf.tell()))
        cb.num_messages += 1
        buf.write(
            _MESSAGE_HEAD.pack(
                Opcode.MESSAGE,
                _MESSAGE_FIXED + len(data),
                channel_id,
                sequence,
                log_time,
                publish_time,
            )
        )
        buf.write(data)
        if buf.tell() > self._Writer__chunk_size:  # type: ignore[attr-defined]
            self._Writer__finalize_chunk()  # type: ignore[attr-defined]


class TrialLogWriter:
    """Writes one trial's MCAP log; use as a context manager so the file is always finished.

    ``write(key, msg, log_time_ns)`` logs one message; keys must be in ``schemas.TOPICS`` and the
    message of the topic's type. Channels of every logged topic are registered up front (so the
    JSON Schemas are in the file even for topics that stay silent); other known keys get their
    channel on first use.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: dict[str, str],
        *,
        flush_interval_ns: int = FLUSH_INTERVAL_NS,
        fsync: bool = False,
        compressed: bool = False,
        keep: Iterable[str] = (),
    ) -> None:
        """``compressed=True`` writes zstd-compressed chunks of at most COMPRESSED_CHUNK_BYTES
        (about 10x smaller; a crash loses the open chunk): for in-process and in-silico runs,
        which can be re-run deterministically. A chunk is written when it is full, not at every
        flush interval (a flush ends the chunk in progress: 100 ms chunks compress worse and
        cost their index records per channel). Live trials keep the unchunked crash-safe form.
        ``fsync=True`` pushes the file to disk at every flush and at the end.
        ``keep``: keys whose records (key, payload, log time) are also kept in ``kept``, in
        file order, for a reader in this process (``decode_records``) instead of a re-read.

        The file is created exclusively: an existing log is never overwritten
        (FileExistsError)."""
        check_metadata(metadata)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._flush_interval_ns = int(flush_interval_ns) if not compressed else None
        self._keep = frozenset(keep)
        #: the records of the ``keep`` keys written so far: (key, payload, log_time_ns)
        self.kept: list[tuple[str, bytes, int]] = []
        self._fsync = fsync
        self._stream: IO[bytes] = open(self.path, "xb")  # noqa: SIM115 - closed in close()
        self._writer: Writer
        if compressed:
            self._writer = _ChunkedWriter(
                self._stream,
                use_chunking=True,
                chunk_size=COMPRESSED_CHUNK_BYTES,
                compression=CompressionType.ZSTD,
            )
        else:
            self._writer = Writer(
                self._stream,
                use_chunking=False,
                compression=CompressionType.NONE,
            )
        self._channels: dict[str, int] = {}
        self._closed = False
        self._last_flush_log_ns: int | None = None
        self._last_flush_wall = time.monotonic()
        self.count = 0
        try:
            self._writer.start(profile=PROFILE, library=f"masc-log {LOG_FORMAT_VERSION}")
            md = {"log_format_version": LOG_FORMAT_VERSION, **metadata}
            self._writer.add_metadata(TRIAL_METADATA, md)
            for key, spec in schemas.TOPICS.items():
                if spec.logged:
                    self._channel(key)
            self.flush()
        except BaseException:
            self._stream.close()
            raise

    def _channel(self, key: str) -> int:
        cid = self._channels.get(key)
        if cid is None:
            spec = schemas.topic(key)
            sid = self._writer.register_schema(
                name=spec.type.__name__, encoding="jsonschema", data=json_schema_bytes(spec)
            )
            cid = self._writer.register_channel(
                topic=key,
                message_encoding="json",
                schema_id=sid,
                metadata={"rate_hz": repr(spec.rate_hz), "logged": str(spec.logged).lower()},
            )
            self._channels[key] = cid
        return cid

    def write(self, key: str, msg: schemas.Message, log_time_ns: int) -> None:
        if self._closed:
            raise RuntimeError(f"log {self.path} is closed")
        spec = schemas.topic(key)
        if not isinstance(msg, spec.type):
            raise TypeError(f"{key} carries {spec.type.__name__}, got {type(msg).__name__}")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError("log_time_ns must be >= 0")
        data = encode(msg)
        self._writer.add_message(
            channel_id=self._channel(key),
            log_time=log_time_ns,
            data=data,
            publish_time=msg.header.t_mono_ns,
            sequence=msg.header.seq & 0xFFFFFFFF,  # MCAP sequence is uint32
        )
        self.count += 1
        if key in self._keep:
            self.kept.append((key, data, log_time_ns))
        if self._flush_interval_ns is None:
            return  # chunked: each chunk is written when full
        if self._last_flush_log_ns is None:
            self._last_flush_log_ns = log_time_ns
        now = time.monotonic()
        if (
            log_time_ns - self._last_flush_log_ns >= self._flush_interval_ns
            or (now - self._last_flush_wall) * 1e9 >= self._flush_interval_ns
        ):
            self.flush()
            self._last_flush_log_ns = log_time_ns
            self._last_flush_wall = now

    def flush(self) -> None:
        """Push everything written so far to the OS (and to disk with ``fsync=True``)."""
        if self._closed:
            return
        self._writer.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())

    def close(self, fsync: bool | None = None) -> None:
        """Finish the file (summary, footer, closing magic) and close it; idempotent.
        ``fsync=True`` pushes it to disk whatever the writer was opened with."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            self._stream.flush()
            if self._fsync if fsync is None else fsync:
                os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def __enter__(self) -> TrialLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; close() is the contract
        try:
            if not getattr(self, "_closed", True):
                self.close()
        except Exception:
            pass


# ---------------------------------------------------------------------------------------------
# Reading


@dataclass
class LogScan:
    """What one pass over a log found."""

    finished: bool = False
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    schemas: dict[str, dict[str, Any]] = field(default_factory=dict)  # key -> JSON Schema
    counts: dict[str, int] = field(default_factory=dict)
    invalid: dict[str, int] = field(default_factory=dict)
    unknown_topics: dict[str, int] = field(default_factory=dict)
    error: str | None = None  # why reading stopped early (truncated or corrupt file)


def _records(stream: IO[bytes], scan: LogScan) -> Iterator[object]:
    """MCAP records in file order, stopping quietly at a truncated or corrupt tail."""
    reader = StreamReader(stream, skip_magic=False, validate_crcs=False)
    try:
        yield from reader.records
    except (McapError, struct.error, ValueError, EOFError) as exc:
        scan.error = f"{type(exc).__name__}: {exc}"


def scan_log(path: str | os.PathLike[str]) -> LogScan:
    """One pass: metadata, schemas, message counts per key, whether the file was finished."""
    scan = LogScan()
    channels: dict[int, Channel] = {}
    schemas_by_id: dict[int, Schema] = {}
    footer = False
    with open(path, "rb") as fh:
        for rec in _records(fh, scan):
            if isinstance(rec, Schema):
                schemas_by_id[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
                sch = schemas_by_id.get(rec.schema_id)
                if sch is not None and sch.encoding == "jsonschema":
                    with contextlib.suppress(ValueError):
                        scan.schemas[rec.topic] = json.loads(sch.data)
            elif isinstance(rec, McapMessage):
                ch = channels.get(rec.channel_id)
                if ch is not None:
                    scan.counts[ch.topic] = scan.counts.get(ch.topic, 0) + 1
            elif isinstance(rec, Metadata):
                scan.metadata[rec.name] = dict(rec.metadata)
            elif isinstance(rec, Footer):
                footer = True
    scan.finished = footer and scan.error is None and is_finished(path)
    return scan


def is_finished(path: str | os.PathLike[str]) -> bool:
    """True when the file was closed properly (summary, footer and closing magic present)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size < 2 * len(_MAGIC):
            return False
        with p.open("rb") as fh:
            fh.seek(size - len(_MAGIC))
            if fh.read(len(_MAGIC)) != _MAGIC:
                return False
            fh.seek(0)
            return make_reader(fh).get_summary() is not None
    except (OSError, McapError, struct.error, ValueError):
        return False


def read_metadata(path: str | os.PathLike[str], name: str = TRIAL_METADATA) -> dict[str, str]:
    """The ``trial`` metadata record (str -> str), also from crashed files; {} if absent."""
    scan = LogScan()
    with open(path, "rb") as fh:
        for rec in _records(fh, scan):
            if isinstance(rec, Metadata) and rec.name == name:
                return dict(rec.metadata)
            if isinstance(rec, McapMessage):
                # The writer puts metadata before any message; stop scanning the data section.
                break
    return {}


def read_log(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    strict: bool = False,
    scan: LogScan | None = None,
) -> Iterator[tuple[str, schemas.Message, int]]:
    """Yield ``(key, message, log_time_ns)`` in file (arrival) order, each message validated.

    Reads finished and crashed files alike: a truncated tail ends the iteration without an
    error (``scan.error`` says why). Messages that fail validation or belong to unknown keys are
    skipped and counted in ``scan`` (``strict=True`` raises instead).
    """
    wanted = set(topics) if topics is not None else None
    scan = scan if scan is not None else LogScan()
    with open(path, "rb") as fh:
        reader = NonSeekingReader(fh, validate_crcs=False)
        it = reader.iter_messages(topics=wanted, log_time_order=False)
        while True:
            try:
                _schema, channel, record = next(it)
            except StopIteration:
                break
            except (McapError, struct.error, ValueError, EOFError) as exc:
                scan.error = f"{type(exc).__name__}: {exc}"
                break
            msg = _decoded(channel.topic, record.data, scan, strict, path)
            if msg is not None:
                yield channel.topic, msg, record.log_time


def _decoded(
    key: str, data: bytes, scan: LogScan, strict: bool, where: object
) -> schemas.Message | None:
    """One record's message, validated; None (counted in ``scan``) for an unknown key or an
    invalid payload (``strict``: raise instead)."""
    spec = schemas.TOPICS.get(key)
    if spec is None:
        if strict:
            raise KeyError(f"unknown topic {key!r} in {where}")
        scan.unknown_topics[key] = scan.unknown_topics.get(key, 0) + 1
        return None
    try:
        msg = spec.type.model_validate_json(data)
    except ValidationError:
        if strict:
            raise
        scan.invalid[key] = scan.invalid.get(key, 0) + 1
        return None
    scan.counts[key] = scan.counts.get(key, 0) + 1
    return msg


def decode_records(
    records: Iterable[tuple[str, bytes, int]],
    *,
    strict: bool = False,
    scan: LogScan | None = None,
) -> Iterator[tuple[str, schemas.Message, int]]:
    """``read_log`` of records already in memory (``TrialLogWriter.kept``): the same
    ``(key, message, log_time_ns)``, validated the same way, without reading the file back."""
    scan = scan if scan is not None else LogScan()
    for key, data, log_time_ns in records:
        msg = _decoded(key, data, scan, strict, "records")
        if msg is not None:
            yield key, msg, log_time_ns


__all__ = [
    "FLUSH_INTERVAL_NS",
    "LOG_FORMAT_VERSION",
    "TRIAL_METADATA",
    "IdentifyingMetadataError",
    "LogScan",
    "TrialLogWriter",
    "check_metadata",
    "decode_records",
    "is_finished",
    "read_log",
    "read_metadata",
    "scan_log",
    "trial_metadata",
]
