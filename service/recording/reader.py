"""Read gearcm recordings, including files cut short by a crash, without loading them whole.

A finished file (footer and summary present) is read through its chunk index. A file without a summary, or
one that ends early, is scanned record by record from the start; the scan stops cleanly at the last complete
record, so every message of every complete chunk is returned. Errors from the mcap library never leak: they
become :class:`~service.exceptions.CorruptRecording` with the file name and the problem.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson
import zstandard
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, CRCValidationError, StreamReader, breakup_chunk

from service.exceptions import CorruptRecording, ForeignRecording, InputNotFound, InvalidInput, ServiceError
from service.recording import protobuf
from service.recording import schemas as s

__all__ = ["RecordingReader", "ChannelInfo", "VibrationBlock", "TopicMessage"]

_MAGIC = b"\x89MCAP0\r\n"
_HEADER_PREFIX = 1 + 8  # opcode + record length
_NS_PER_S = 1_000_000_000
#: What the mcap library, zstd and record parsing raise on damaged data.
_DATA_ERRORS = (
    McapError,
    CRCValidationError,
    zstandard.ZstdError,
    struct.error,
    UnicodeDecodeError,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    EOFError,
    OverflowError,
)


@dataclass(frozen=True)
class ChannelInfo:
    """A vibration channel of a recording.

    Attributes
    ----------
    name : str
        Channel name; the topic is ``/vibration/<name>``.
    topic : str
    quantity, unit : str
    sample_rate_hz : float
        Sampling rate (Hz).
    n_samples : int or None
        Number of samples, when the file says (finished gearcm files do; truncated files do not).
    """

    name: str
    topic: str
    quantity: str
    unit: str
    sample_rate_hz: float
    n_samples: int | None


@dataclass(frozen=True)
class VibrationBlock:
    """One ``gearcm.VibrationBlock.v1`` message, decoded.

    Attributes
    ----------
    channel : str
    time_ns : int
        Time of the first sample (ns), from the message's ``timestamp``.
    quantity, unit : str
    sample_rate_hz : float
    samples : ndarray, shape (n,)
        float64.
    """

    channel: str
    time_ns: int
    quantity: str
    unit: str
    sample_rate_hz: float
    samples: np.ndarray


@dataclass(frozen=True)
class TopicMessage:
    """One JSON message of any topic, decoded: its MCAP log time (ns) and content."""

    topic: str
    schema_name: str | None
    log_time_ns: int
    data: dict


class _Truncated(Exception):
    """Internal: a read ran past the end of the file."""

    def __init__(self, offset: int):
        super().__init__(offset)
        self.offset = offset


class _ExactReader:
    """A read-only view of ``raw`` that never reads past ``size`` and keeps its own position.

    Short reads raise :class:`_Truncated` instead of returning partial data, which is what lets a scan stop
    cleanly at the last complete record. Keeping the position here (and seeking before each read) lets
    several iterators share one file handle.
    """

    def __init__(self, raw: IO[bytes], size: int, position: int = 0):
        self._raw = raw
        self._size = size
        self._position = position

    def read(self, n: int) -> bytes:
        if self._position + n > self._size:
            raise _Truncated(self._position)
        self._raw.seek(self._position)
        data = self._raw.read(n)
        if len(data) != n:
            raise _Truncated(self._position)
        self._position += n
        return data


def _decode_metadata_value(value: str) -> Any:
    try:
        return orjson.loads(value)
    except orjson.JSONDecodeError:
        return value  # written by a logger that stores plain strings


class RecordingReader:
    """Reads one MCAP recording of the gearcm profile.

    Parameters
    ----------
    path_or_stream : str, os.PathLike or seekable binary stream
    require_vibration : bool
        If True (default), a valid MCAP file without a ``gearcm.VibrationBlock.v1`` channel raises
        :class:`ForeignRecording`.

    Raises
    ------
    InputNotFound
        The path does not exist.
    CorruptRecording
        Not an MCAP file, truncated inside its header (or, with ``require_vibration``, before its first
        complete chunk), or damaged so that it cannot be decoded.
    ForeignRecording
        Valid MCAP without a gearcm vibration channel (when ``require_vibration``).

    Notes
    -----
    Finished files are read in log-time order through their index; files without an index are read in file
    order (gearcm writers write in log-time order). Not thread-safe: use one reader per thread.
    """

    def __init__(self, path_or_stream: str | os.PathLike | IO[bytes], *, require_vibration: bool = True):
        self._owns_file = isinstance(path_or_stream, (str, os.PathLike))
        if self._owns_file:
            self.name = str(path_or_stream)
            try:
                self._file: IO[bytes] = open(Path(path_or_stream), "rb")
            except FileNotFoundError:
                raise InputNotFound(f"{self.name}: no such recording") from None
            except IsADirectoryError:
                raise InvalidInput(f"{self.name}: is a directory, not a recording") from None
        else:
            self._file = path_or_stream
            self.name = str(getattr(path_or_stream, "name", "<stream>"))
            if not (hasattr(self._file, "seekable") and self._file.seekable()):
                raise InvalidInput(f"{self.name}: the reader needs a seekable stream (use a temporary file)")
        self._seeking: SeekingReader | None = None
        self._summary = None
        self._truncated = False
        self._metadata: dict[str, dict] | None = None
        self._channels: list[ChannelInfo] | None = None
        try:
            self._open()
            if require_vibration:
                self._require_vibration()
        except BaseException:
            self.close()
            raise

    # -- opening --------------------------------------------------------------------------------------------

    def _corrupt(self, problem: str) -> CorruptRecording:
        return CorruptRecording(f"{self.name}: {problem}")

    def _open(self) -> None:
        f = self._file
        self._size = size = f.seek(0, os.SEEK_END)
        f.seek(0)
        head = f.read(MAGIC_SIZE)
        if size == 0:
            raise self._corrupt("the file is empty, not an MCAP recording")
        if head != _MAGIC[: len(head)] or len(head) < MAGIC_SIZE:
            if head == _MAGIC[: len(head)]:
                raise self._corrupt(f"truncated inside the MCAP magic ({size} bytes)")
            raise self._corrupt(f"not an MCAP file (it starts with {head!r}, not the MCAP magic)")
        prefix = f.read(_HEADER_PREFIX)
        if len(prefix) < _HEADER_PREFIX:
            raise self._corrupt(f"truncated inside the header record ({size} bytes)")
        opcode, length = struct.unpack("<BQ", prefix)
        if opcode != Opcode.HEADER:
            raise self._corrupt(f"the first record is not an MCAP header (opcode 0x{opcode:02x})")
        header_end = MAGIC_SIZE + _HEADER_PREFIX + length
        if header_end > size:
            raise self._corrupt(f"truncated inside the header record ({size} of {header_end} bytes)")

        footer_at = size - MAGIC_SIZE - FOOTER_SIZE
        complete = False
        if footer_at >= header_end:
            f.seek(footer_at)
            tail = f.read(FOOTER_SIZE + MAGIC_SIZE)
            complete = tail[0] == Opcode.FOOTER and tail[-MAGIC_SIZE:] == _MAGIC
        self._truncated = not complete
        if complete:
            f.seek(0)
            try:
                self._seeking = SeekingReader(f, validate_crcs=True, record_size_limit=size)
                summary = self._seeking.get_summary()
            except _DATA_ERRORS as e:
                raise self._corrupt(f"the summary section is unreadable ({type(e).__name__}: {e})") from e
            if summary is not None and summary.chunk_indexes:
                self._summary = summary

    def _require_vibration(self) -> None:
        seen_schemas: set[str] = set()
        for schema, channel in self._iter_channel_records():
            if schema is not None:
                seen_schemas.add(schema.name)
            if self._is_vibration(schema, channel):
                return
        if self._truncated:
            raise self._corrupt(
                f"truncated ({self._size} bytes) before the first complete chunk with vibration data"
            )
        found = ", ".join(sorted(seen_schemas)) or "none"
        raise ForeignRecording(
            f"{self.name}: valid MCAP but not a gearcm recording: no {s.VIBRATION_BLOCK} (protobuf) or "
            f"{s.VIBRATION_BLOCK_JSON} (json) channel (schemas found: {found})"
        )

    # -- low level ------------------------------------------------------------------------------------------

    @property
    def is_truncated(self) -> bool:
        """True if the file has no footer (cut short, e.g. by a crash); it is read up to its last record."""
        return self._truncated

    @property
    def is_indexed(self) -> bool:
        """True if the file has a summary with a chunk index (read by seeking), False if it is scanned."""
        return self._summary is not None

    @staticmethod
    def _is_vibration(schema: Schema | None, channel: Channel) -> bool:
        return (
            schema is not None
            and schema.name in s.VIBRATION_SCHEMAS
            and (schema.encoding, channel.message_encoding) == s.encodings(schema.name)
        )

    def _guard(self, records: Iterable, what: str) -> Iterator:
        """Re-raise anything a damaged file makes the mcap library (or decoding) raise as CorruptRecording."""
        try:
            yield from records
        except ServiceError:
            raise
        except _DATA_ERRORS as e:
            raise self._corrupt(f"{what}: {type(e).__name__}: {e}") from e

    def _scan_records(self) -> Iterator[Any]:
        """Every top-level record in file order, chunks not decompressed; stops at the last complete one."""
        reader = StreamReader(_ExactReader(self._file, self._size), emit_chunks=True, record_size_limit=None)
        try:
            yield from reader.records
        except _Truncated as cut:
            if not self._truncated:
                raise self._corrupt(f"the record at byte {cut.offset} runs past the end of the file") from cut

    def _scan_messages(self, topics: set[str] | None, with_channels: bool = False) -> Iterator[Any]:
        """Scan the file, yielding ``(schema, channel, message)``; also ``(schema, channel, None)`` for every
        channel record if ``with_channels``."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in self._scan_records():
            inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else (record,)
            for item in inner:
                if isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, Channel):
                    if item.schema_id and item.schema_id not in schemas:
                        raise McapError(f"channel {item.topic!r} refers to unknown schema {item.schema_id}")
                    known = channels.get(item.id)
                    channels[item.id] = item
                    if with_channels and known is None:  # the summary repeats the channel records
                        yield schemas.get(item.schema_id), item, None
                elif isinstance(item, Message):
                    channel = channels.get(item.channel_id)
                    if channel is None:
                        raise McapError(f"message refers to unknown channel {item.channel_id}")
                    if topics is None or channel.topic in topics:
                        yield schemas.get(channel.schema_id), channel, item

    def _iter_messages(self, topics: set[str] | None) -> Iterator[tuple[Schema | None, Channel, Message]]:
        if self._summary is not None:
            assert self._seeking is not None
            records = self._seeking.iter_messages(topics=None if topics is None else sorted(topics))
        else:
            records = self._scan_messages(topics)
        return self._guard(records, "cannot read messages")

    def _iter_channel_records(self) -> Iterator[tuple[Schema | None, Channel]]:
        if self._summary is not None:
            for channel in self._summary.channels.values():
                yield self._summary.schemas.get(channel.schema_id), channel
            return
        for schema, channel, message in self._guard(self._scan_messages(set(), True), "cannot read channels"):
            if message is None:
                yield schema, channel

    # -- public API -----------------------------------------------------------------------------------------

    def metadata(self) -> dict[str, dict]:
        """Metadata records by name, values JSON-decoded (records with the same name are merged)."""
        if self._metadata is None:
            if self._summary is not None:
                assert self._seeking is not None
                records: Iterable = self._seeking.iter_metadata()
            else:
                records = (r for r in self._scan_records() if isinstance(r, Metadata))
            result: dict[str, dict] = {}
            for record in self._guard(records, "cannot read metadata"):
                values = {key: _decode_metadata_value(value) for key, value in record.metadata.items()}
                result.setdefault(record.name, {}).update(values)
            self._metadata = result
        return {name: dict(values) for name, values in self._metadata.items()}

    def topics(self) -> dict[str, str | None]:
        """Topic -> schema name (None for schemaless channels), in the order the channels were registered."""
        records = self._iter_channel_records()
        return {channel.topic: None if schema is None else schema.name for schema, channel in records}

    def channels(self) -> list[ChannelInfo]:
        """The vibration channels, in the order they were registered.

        Quantity, unit and rate come from the channel metadata the gearcm writer stores, or else from the
        channel's first message; ``n_samples`` from the ``gearcm.channels`` metadata record, if present.
        """
        if self._channels is not None:
            return list(self._channels)
        counts = self.metadata().get(s.METADATA_CHANNELS, {})
        vibration = [c for schema, c in self._iter_channel_records() if self._is_vibration(schema, c)]
        infos = []
        for channel in vibration:
            name = s.channel_from_topic(channel.topic)
            md = channel.metadata
            if all(key in md for key in ("quantity", "unit", "sample_rate_hz")):
                try:
                    quantity, unit, rate = md["quantity"], md["unit"], float(md["sample_rate_hz"])
                except ValueError as e:
                    raise self._corrupt(f"channel {channel.topic}: bad sample_rate_hz metadata ({e})") from e
            else:
                first = next(self.iter_blocks(name), None)
                if first is None:
                    continue
                quantity, unit, rate = first.quantity, first.unit, first.sample_rate_hz
            n_samples = counts.get(name, {}).get("n_samples") if isinstance(counts.get(name), dict) else None
            infos.append(ChannelInfo(name, channel.topic, quantity, unit, rate, n_samples))
        self._channels = infos
        return list(infos)

    def _decode_block(self, channel: Channel, message: Message) -> VibrationBlock:
        if channel.message_encoding == "protobuf":
            return self._decode_protobuf_block(channel, message)
        try:
            data = orjson.loads(message.data)
            timestamp = data["timestamp"]
            samples = np.asarray(data["samples"], dtype=np.float64)
            if samples.ndim != 1:
                raise ValueError(f"samples has shape {samples.shape}, expected a flat array")
            rate = float(data["sample_rate_hz"])
            if not rate > 0:
                raise ValueError(f"sample_rate_hz is {rate}")
            return VibrationBlock(
                channel=s.channel_from_topic(channel.topic),
                time_ns=int(timestamp["sec"]) * _NS_PER_S + int(timestamp["nsec"]),
                quantity=str(data["quantity"]),
                unit=str(data["unit"]),
                sample_rate_hz=rate,
                samples=samples,
            )
        except (orjson.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            raise self._corrupt(
                f"message on {channel.topic} at log time {message.log_time} ns is not a valid "
                f"{s.VIBRATION_BLOCK_JSON} ({type(e).__name__}: {e})"
            ) from e

    def _decode_protobuf_block(self, channel: Channel, message: Message) -> VibrationBlock:
        try:
            data = protobuf.decode_block(message.data)
        except protobuf.WireError as e:
            raise self._corrupt(
                f"message on {channel.topic} at log time {message.log_time} ns is not a valid "
                f"{s.VIBRATION_BLOCK} ({e})"
            ) from e
        if not data["sample_rate_hz"] > 0 or not math.isfinite(data["sample_rate_hz"]):
            raise self._corrupt(
                f"message on {channel.topic} at log time {message.log_time} ns has sample_rate_hz "
                f"{data['sample_rate_hz']}"
            )
        return VibrationBlock(
            channel=s.channel_from_topic(channel.topic),
            time_ns=data["time_ns"],
            quantity=data["quantity"],
            unit=data["unit"],
            sample_rate_hz=data["sample_rate_hz"],
            samples=data["samples"],
        )

    def iter_blocks(self, channel: str | None = None) -> Iterator[VibrationBlock]:
        """Vibration blocks one at a time (all channels interleaved by time, or one channel).

        Raises InvalidInput if ``channel`` is not in the file.
        """
        if self._summary is not None:
            topics = {c.topic for schema, c in self._iter_channel_records() if self._is_vibration(schema, c)}
            if channel is not None:
                topic = s.vibration_topic(channel)
                if topic not in topics:
                    raise self._no_channel(channel, topics)
                topics = {topic}
        else:
            topics = None if channel is None else {s.vibration_topic(channel)}
        seen = False
        for schema, ch, message in self._iter_messages(topics):
            if self._is_vibration(schema, ch):
                seen = True
                yield self._decode_block(ch, message)
        if channel is not None and not seen and self._summary is None:
            raise self._no_channel(channel, None)

    def _no_channel(self, channel: str, topics: set[str] | None) -> InvalidInput:
        known = sorted(s.channel_from_topic(t) for t in topics) if topics is not None else None
        listing = f"; channels: {', '.join(known) or 'none'}" if known is not None else ""
        return InvalidInput(f"{self.name}: no vibration channel {channel!r}{listing}")

    def iter_windows(
        self, channel: str, window_s: float, hop_s: float | None = None
    ) -> Iterator[tuple[int, np.ndarray]]:
        """Fixed-length windows of one channel, holding at most about one window plus one block in memory.

        Parameters
        ----------
        channel : str
        window_s : float
            Window length (s), rounded to whole samples.
        hop_s : float, optional
            Step between window starts (s); defaults to ``window_s`` (no overlap).

        Yields
        ------
        start_time_ns : int
            Time of the window's first sample (ns).
        window : ndarray, shape (n_window,)
            float64 samples (a copy).

        Notes
        -----
        A gap in time or a change of sample rate between blocks starts a new segment: windows never span a
        gap, and the incomplete tail before a gap is dropped.
        """
        if not window_s > 0 or (hop_s is not None and not hop_s > 0):
            raise InvalidInput(f"window_s and hop_s must be positive, got {window_s} and {hop_s}")
        hop_s = window_s if hop_s is None else hop_s
        rate = None
        expected_ns = 0
        for block in self.iter_blocks(channel):
            if block.sample_rate_hz != rate or abs(block.time_ns - expected_ns) * rate > 0.5 * _NS_PER_S:
                rate = block.sample_rate_hz
                n_window = max(1, round(window_s * rate))
                n_hop = max(1, round(hop_s * rate))
                segment_start_ns, received, buffer_start, next_start = block.time_ns, 0, 0, 0
                buffer = np.empty(0)
            buffer = np.concatenate((buffer, block.samples))
            received += block.samples.size
            expected_ns = segment_start_ns + round(received * _NS_PER_S / rate)
            while next_start + n_window <= buffer_start + buffer.size:
                i = next_start - buffer_start
                yield segment_start_ns + round(next_start * _NS_PER_S / rate), buffer[i : i + n_window].copy()
                next_start += n_hop
            drop = min(next_start - buffer_start, buffer.size)
            if drop > 0:
                buffer = buffer[drop:]
                buffer_start += drop

    def read_channel(self, channel: str) -> np.ndarray:
        """All samples of one channel, concatenated (float64). For small files; use iter_windows otherwise."""
        parts = [block.samples for block in self.iter_blocks(channel)]
        return np.concatenate(parts) if parts else np.empty(0)

    def iter_topic(self, topic: str) -> Iterator[TopicMessage]:
        """Decoded messages of one topic (``/features``, ``/diagnosis``, ``/operating_state``, ...) as dicts.

        Yields nothing if the topic is absent. Protobuf vibration blocks come as the dict of
        :func:`.protobuf.decode_block`. Raises ForeignRecording for a topic whose messages are neither JSON
        nor gearcm protobuf blocks.
        """
        for schema, channel, message in self._iter_messages({topic}):
            if schema is not None and schema.name == s.VIBRATION_BLOCK and self._is_vibration(schema, channel):
                block = self._decode_protobuf_block(channel, message)
                data = {"time_ns": block.time_ns, "channel": block.channel, "quantity": block.quantity,
                        "unit": block.unit, "sample_rate_hz": block.sample_rate_hz, "samples": block.samples}
                yield TopicMessage(topic, schema.name, message.log_time, data)
                continue
            if channel.message_encoding != s.MESSAGE_ENCODING:
                raise ForeignRecording(
                    f"{self.name}: topic {topic} has {channel.message_encoding!r} messages; gearcm reads json"
                )
            try:
                data = orjson.loads(message.data)
            except orjson.JSONDecodeError as e:
                raise self._corrupt(f"message on {topic} at log time {message.log_time} ns: {e}") from e
            yield TopicMessage(topic, None if schema is None else schema.name, message.log_time, data)

    # -- lifetime -------------------------------------------------------------------------------------------

    def close(self) -> None:
        """Close the file if the reader opened it."""
        if self._owns_file:
            self._file.close()

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
