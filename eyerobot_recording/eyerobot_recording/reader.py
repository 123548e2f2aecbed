"""Reading eyerobot bags, with recovery of what a killed writer or a damaged disk left.

A bag is a directory `<name>/` with `<name>_0.mcap` (and `<name>_1.mcap` ..., read in
order) and `metadata.yaml`, or a bare .mcap file. A file with an intact summary is read
chunk by chunk by its index, skipping (and reporting) a chunk that cannot be read; any
other is read as a stream up to the damage. Either way a file not read whole marks the
bag `recovered` (docs/architecture.md, "Bags").

    bag = open_bag('runs/demo')           # BagError if there is nothing to read
    for topic, type_name, log_time_ns, message in read_messages(bag, [topic]): ...

Every function taking `bag` also takes a path (str or Path) and opens it.
"""

import functools
import re
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import NamedTuple

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader, breakup_chunk

from eyerobot_common.cli import YAML_ERRORS, load_yaml
from eyerobot_common.messages import UnknownMessageType, message_class

from .bag_format import MESSAGE_ENCODING, RECORDER_METADATA, BagError

_MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = 1 + 8        # a record's opcode (uint8) and length (uint64)
_FOOTER = _RECORD_HEAD + 20  # summary_start, summary_offset_start (uint64), summary_crc
_POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
_CDR_LE = b'\x00\x01'
_POSE_BYTES = 7 * 8  # a PoseStamped's CDR ends with its 7 float64 (position, orientation)


class RawMessage(NamedTuple):
    """One message as recorded: CDR bytes, log time = receive time [ns], and the
    definition of its type the bag holds (ros2msg text; '' if none)."""

    topic: str
    type: str          # 'pkg/msg/Type'
    log_time_ns: int
    data: bytes
    definition: str = ''


@dataclass(frozen=True)
class TopicInfo:
    """A topic of the bag: type, number of messages, first and last log time [ns]."""

    name: str
    type: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    # The publishers' QoS as the recorder stored it (rosbag2's offered_qos_profiles: a
    # dict per publisher, keys as in writer.qos_dict) and the type's hash ('RIHS01_...').
    qos_profiles: tuple = ()
    type_hash: str = ''

    @property
    def span_s(self) -> float:
        if self.first_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) * 1e-9

    @property
    def rate_hz(self) -> float | None:
        """(count - 1) over the log-time span [Hz]; None with fewer than 2 messages."""
        span = self.span_s
        return (self.count - 1) / span if self.count >= 2 and span > 0 else None


@dataclass
class _Index:
    """What an intact summary section says (see `_read_index`)."""

    chunks: list[ChunkIndex]            # in file order
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    metadata: list[MetadataIndex]
    statistics: Statistics | None


@dataclass
class _FileScan:
    path: Path
    size: int
    messages: int = 0        # complete messages kept (a stream read stops after as many)
    complete: bool = False   # read whole (to the footer, or every chunk) without damage
    good_bytes: int = 0      # a stream read: the complete records end here
    problems: list[str] = field(default_factory=list)
    index: _Index | None = None          # set: the file is read by its chunk index
    bad_chunks: set[int] = field(default_factory=set)  # their offsets: skipped
    lost: int | None = 0     # messages lost, None: unknown (a torn file)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata_records: list[Metadata] = field(default_factory=list)

    @property
    def problem(self) -> str | None:
        return '; '.join(self.problems) if self.problems else None


@dataclass
class Bag:
    """An opened bag: what one read of its files found (see `open_bag`)."""

    path: Path
    files: list[_FileScan]
    topics: dict[str, TopicInfo]
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)  # MCAP metadata

    @property
    def size_bytes(self) -> int:
        return sum(f.size for f in self.files)

    @property
    def message_count(self) -> int:
        return sum(f.messages for f in self.files)

    @property
    def recovered(self) -> bool:
        """True if a file was truncated or damaged and only its complete records were kept."""
        return any(not f.complete for f in self.files)

    @property
    def problems(self) -> list[str]:
        return [p for f in self.files for p in f.problems]

    @property
    def lost_messages(self) -> int | None:
        """Messages the files' indexes list and that could not be read (0 for a bag read
        whole); None if some file cannot tell (one cut short, without its index)."""
        lost = [f.lost for f in self.files]
        return None if None in lost else sum(lost)

    @property
    def start_ns(self) -> int | None:
        firsts = [t.first_ns for t in self.topics.values() if t.first_ns is not None]
        return min(firsts) if firsts else None

    @property
    def end_ns(self) -> int | None:
        lasts = [t.last_ns for t in self.topics.values() if t.last_ns is not None]
        return max(lasts) if lasts else None

    @property
    def recorder_metadata(self) -> dict[str, str] | None:
        return self.metadata.get(RECORDER_METADATA)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        return iter_messages(self, topics)


class _Truncated(Exception):
    """The file ended inside a record."""


class _ExactReader:
    """A file whose reads return exactly what was asked for, or raise _Truncated.

    mcap's ReadDataStream takes a short read for data; with this, a record cut by
    the end of the file is never mistaken for a complete one.
    """

    def __init__(self, file):
        self._file = file
        self.offset = 0

    def read(self, size: int = -1) -> bytes:
        data = self._file.read(size)
        self.offset += len(data)
        if size is not None and size >= 0 and len(data) < size:
            raise _Truncated
        return data


def _records(scan: _FileScan, limit_messages: int | None = None):
    """The complete records of one file read as a stream, in order; fills scan.complete
    and scan.problems."""
    with open(scan.path, 'rb') as file:
        reader = _ExactReader(file)
        records = StreamReader(reader, validate_crcs=True).records
        kept = 0
        while True:
            try:
                record = next(records)
            except StopIteration:
                scan.complete = True
                return
            except _Truncated:
                scan.problems.append(
                    f'{scan.path}: truncated (no MCAP footer: the writer did not close the '
                    f'file; killed?): the complete records end at byte {scan.good_bytes} of '
                    f'{scan.size}')
                return
            except Exception as error:  # noqa: BLE001 (any failure to parse is damage)
                reason = str(error) or type(error).__name__
                scan.problems.append(f'{scan.path}: damaged after byte {scan.good_bytes} of '
                                     f'{scan.size} ({reason}); reading stopped there')
                return
            scan.good_bytes = reader.offset
            if isinstance(record, Message):
                if limit_messages is not None and kept >= limit_messages:
                    return
                kept += 1
            yield record


def _record_body(file, offset: int, opcode: int, length: int | None = None) -> bytes:
    """The body of the record of `opcode` at `offset` (its whole length `length`, if
    known); ValueError if the file holds no such record there."""
    file.seek(offset)
    head = file.read(_RECORD_HEAD)
    if len(head) < _RECORD_HEAD or head[0] != opcode:
        raise ValueError(f'no {Opcode(opcode).name.lower()} record at byte {offset}')
    body_length = struct.unpack('<Q', head[1:])[0]
    if length is not None and body_length != length - _RECORD_HEAD:
        raise ValueError(f'the record at byte {offset} is {body_length + _RECORD_HEAD} '
                         f'bytes long, its index says {length}')
    body = file.read(body_length)
    if len(body) < body_length:
        raise ValueError(f'the file ends inside the record at byte {offset}')
    return body


def _read_index(file, size: int) -> _Index | None:
    """The summary of a file that ends with an MCAP footer, if its CRC checks and it
    lists chunks; None otherwise (no footer, no summary, damage, no CRC to check it by)."""
    if size < 2 * len(_MAGIC) + _FOOTER:
        return None
    footer_start = size - len(_MAGIC) - _FOOTER
    file.seek(footer_start)
    tail = file.read(_FOOTER + len(_MAGIC))
    if tail[_FOOTER:] != _MAGIC or tail[0] != Opcode.FOOTER or \
            struct.unpack('<Q', tail[1:9])[0] != _FOOTER - _RECORD_HEAD:
        return None
    summary_start, _, crc = struct.unpack('<QQI', tail[_RECORD_HEAD:_FOOTER])
    if summary_start == 0 or crc == 0 or not len(_MAGIC) <= summary_start <= footer_start:
        return None
    file.seek(summary_start)
    summary = file.read(footer_start - summary_start)
    if zlib.crc32(tail[:_FOOTER - 4], zlib.crc32(summary)) != crc:
        return None
    index = _Index([], {}, {}, [], None)
    try:
        stream = ReadDataStream(BytesIO(summary))
        while stream.count < len(summary):
            opcode, length = stream.read1(), stream.read8()
            body = ReadDataStream(BytesIO(stream.read(length)))
            if opcode == Opcode.CHUNK_INDEX:
                index.chunks.append(ChunkIndex.read(body))
            elif opcode == Opcode.SCHEMA:
                schema = Schema.read(body)
                index.schemas[schema.id] = schema
            elif opcode == Opcode.CHANNEL:
                channel = Channel.read(body)
                index.channels[channel.id] = channel
            elif opcode == Opcode.METADATA_INDEX:
                index.metadata.append(MetadataIndex.read(body))
            elif opcode == Opcode.STATISTICS:
                index.statistics = Statistics.read(body)
    except Exception:  # noqa: BLE001 (a summary that does not parse is no index)
        return None
    if not index.chunks:
        return None
    index.chunks.sort(key=lambda chunk: chunk.chunk_start_offset)
    index.metadata.sort(key=lambda entry: entry.offset)
    return index


def _chunk_records(file, chunk: ChunkIndex) -> list:
    """The records of the chunk at `chunk`'s offset, its CRC checked; any exception
    means the chunk cannot be read."""
    body = _record_body(file, chunk.chunk_start_offset, Opcode.CHUNK, chunk.chunk_length)
    return breakup_chunk(Chunk.read(ReadDataStream(BytesIO(body))), validate_crc=True)


def _indexed_count(file, chunk: ChunkIndex) -> int | None:
    """How many messages the chunk's message index records list; None if it has none
    or one cannot be read."""
    if not chunk.message_index_offsets:
        return None
    count = 0
    try:
        for offset in chunk.message_index_offsets.values():
            body = _record_body(file, offset, Opcode.MESSAGE_INDEX)
            count += len(MessageIndex.read(ReadDataStream(BytesIO(body))).records)
    except Exception:  # noqa: BLE001 (a damaged index cannot tell)
        return None
    return count


def _bag_files(path: Path) -> list[Path]:
    if path.is_dir():
        files = [p for p in path.glob('*.mcap') if p.is_file()]
        listed = _listed_files(path)
        if listed:  # metadata.yaml's order, then any file it does not list
            files = [p for p in listed if p in files] + sorted(
                (p for p in files if p not in listed), key=_natural_key)
        else:
            files.sort(key=_natural_key)
        if not files:
            raise BagError(f'{path}: no .mcap file in this directory (a bag directory holds '
                           f'<name>_0.mcap and metadata.yaml)')
        return files
    if path.name == 'metadata.yaml':
        return _bag_files(path.parent)
    return [path]


def _listed_files(directory: Path) -> list[Path]:
    try:
        text = (directory / 'metadata.yaml').read_text(encoding='utf-8')
        names = load_yaml(text)['rosbag2_bagfile_information']['relative_file_paths']
        return [directory / str(name) for name in names]
    except (OSError, *YAML_ERRORS, KeyError, TypeError):  # no rosbag2 metadata: no list
        return []


def _natural_key(path: Path):
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', path.name)]


def _check_start(path: Path) -> int:
    """The file's size; BagError if it cannot be an MCAP file at all."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as file:
            start = file.read(len(_MAGIC))
    except OSError as error:
        raise BagError(f'{path}: cannot read: {error.strerror or error}') from None
    if size == 0:
        raise BagError(f'{path}: empty file (0 bytes): nothing was recorded in it')
    if start != _MAGIC:
        if _MAGIC.startswith(start):
            raise BagError(f'{path}: truncated to {size} bytes, inside the MCAP magic: '
                           'nothing to recover')
        raise BagError(f'{path}: not an MCAP file (it does not start with the MCAP magic)')
    return size


def _count(counts: dict, message: Message) -> None:
    entry = counts.get(message.channel_id)
    t = message.log_time
    if entry is None:
        counts[message.channel_id] = [1, t, t]
    else:
        entry[0] += 1
        entry[1], entry[2] = min(entry[1], t), max(entry[2], t)


def _scan_indexed(scan: _FileScan, file, index: _Index, counts: dict) -> None:
    """Read a file chunk by chunk by its index; a chunk that cannot be read is skipped."""
    scan.index = index
    scan.schemas.update(index.schemas)
    scan.channels.update(index.channels)
    unknown = 0
    for number, chunk in enumerate(index.chunks, start=1):
        try:
            records = _chunk_records(file, chunk)
        except Exception as error:  # noqa: BLE001 (any failure to read it is damage)
            scan.bad_chunks.add(chunk.chunk_start_offset)
            lost = _indexed_count(file, chunk)
            end = chunk.chunk_start_offset + chunk.chunk_length
            scan.problems.append(
                f'{scan.path}: chunk {number} of {len(index.chunks)} (bytes '
                f'{chunk.chunk_start_offset}-{end} of {scan.size}) is damaged '
                f'({str(error) or type(error).__name__}): skipped, '
                + (f'{lost} messages lost (its message index says)' if lost is not None
                   else 'its messages lost (how many: no message index tells)')
                + '; the other chunks are read')
            continue
        for record in records:
            if isinstance(record, Message):
                if record.channel_id in scan.channels:
                    scan.messages += 1
                    _count(counts, record)
                else:
                    unknown += 1
            elif isinstance(record, Schema):
                scan.schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                scan.channels.setdefault(record.id, record)
    if unknown:
        scan.problems.append(f'{scan.path}: {unknown} messages on channels that are never '
                             'defined: left out')
    for entry in index.metadata:
        try:
            body = _record_body(file, entry.offset, Opcode.METADATA, entry.length)
            scan.metadata_records.append(Metadata.read(ReadDataStream(BytesIO(body))))
        except Exception as error:  # noqa: BLE001
            scan.problems.append(f'{scan.path}: metadata record {entry.name!r} (byte '
                                 f'{entry.offset}) is damaged ({error}): left out')
    scan.complete = not scan.problems
    listed = index.statistics.message_count if index.statistics else None
    if listed is not None:
        scan.lost = listed - scan.messages
    else:
        lost = [_indexed_count(file, c) for c in index.chunks
                if c.chunk_start_offset in scan.bad_chunks]
        scan.lost = None if None in lost else sum(lost) + unknown


def _scan_stream(scan: _FileScan, counts: dict) -> bool:
    """Read a file as a stream up to its end or the first damage; False if it ends
    before the end of its header (nothing to recover)."""
    header_seen = False
    records = _records(scan)
    for record in records:
        if isinstance(record, Message):
            if record.channel_id not in scan.channels:
                scan.problems.append(
                    f'{scan.path}: damaged after byte {scan.good_bytes}: a message on '
                    f'channel {record.channel_id}, which was never defined; reading stopped '
                    'there')
                scan.complete = False
                break
            scan.messages += 1
            _count(counts, record)
        elif isinstance(record, Header):
            header_seen = True
        elif isinstance(record, Schema):
            scan.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            scan.channels.setdefault(record.id, record)
        elif isinstance(record, Metadata):
            scan.metadata_records.append(record)
    records.close()
    if not scan.complete:
        scan.lost = None
        if header_seen:
            scan.problems[-1] += f'; {scan.messages} messages recovered'
    return header_seen


def _scan(path: Path, size: int) -> tuple[_FileScan, dict]:
    """One file read once through: by its index if it has an intact one, else as a
    stream; (the scan, {channel id: [count, first log time, last log time]})."""
    with open(path, 'rb') as file:
        index = _read_index(file, size)
        if index is not None:
            scan, counts = _FileScan(path, size), {}
            _scan_indexed(scan, file, index, counts)
            listed = index.statistics.message_count if index.statistics else None
            if scan.bad_chunks or listed is None or scan.messages == listed:
                return scan, counts
            # Messages outside the chunks (the index does not list them): as a stream.
    scan, counts = _FileScan(path, size), {}
    if not _scan_stream(scan, counts):
        raise BagError(f'{path}: truncated before the end of its MCAP header '
                       f'({size} bytes): nothing to recover')
    return scan, counts


def open_bag(path: str | Path) -> Bag:
    """Open a bag directory or a bare .mcap file and read it once through.

    Raises BagError (with what is wrong) for a missing path, a directory without an
    .mcap file, an empty file, a file that is not MCAP, or a file that ends before
    its MCAP header. A truncated or damaged file is not an error: its complete
    records (a file with an index: its readable chunks) are kept, `recovered` is True
    and `problems` says what happened.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    files = _bag_files(path)
    scans, errors = [], []
    topics: dict[str, dict] = {}
    metadata: dict[str, dict[str, str]] = {}
    for file in files:
        try:  # in a split bag, one bad file (the last, killed) is noted, the others read
            scan, counts = _scan(file, _check_start(file))
        except BagError as error:
            if len(files) == 1:
                raise
            errors.append(str(error))
            scans.append(_FileScan(file, file.stat().st_size if file.exists() else 0,
                                   problems=[f'{error}; 0 messages recovered'], lost=None))
            continue
        scans.append(scan)
        for channel in scan.channels.values():
            entry = topics.setdefault(channel.topic, {
                'name': channel.topic, 'type': _schema_name(scan, channel), 'count': 0,
                'first_ns': None, 'last_ns': None,
                'qos_profiles': _qos_profiles(channel.metadata),
                'type_hash': str(channel.metadata.get('topic_type_hash', ''))})
            if channel.id in counts:
                count, first, last = counts[channel.id]
                entry['count'] += count
                entry['first_ns'] = first if entry['first_ns'] is None else min(
                    entry['first_ns'], first)
                entry['last_ns'] = last if entry['last_ns'] is None else max(
                    entry['last_ns'], last)
        for record in scan.metadata_records:
            metadata[record.name] = dict(record.metadata)
    if len(errors) == len(files):
        raise BagError('; '.join(errors))
    return Bag(path=path, files=scans,
               topics={name: TopicInfo(**topics[name]) for name in sorted(topics)},
               metadata=metadata)


def _schema_name(scan: _FileScan, channel: Channel) -> str:
    schema = scan.schemas.get(channel.schema_id)
    return schema.name if schema is not None else ''


def _qos_profiles(channel_metadata: dict) -> tuple:
    """The publishers' QoS dicts of a channel's 'offered_qos_profiles' YAML; () if the
    channel has none or it cannot be read (a bag of another writer)."""
    try:
        profiles = load_yaml(channel_metadata.get('offered_qos_profiles') or '[]')
    except YAML_ERRORS:
        return ()
    if not isinstance(profiles, list):
        return ()
    return tuple(p for p in profiles if isinstance(p, dict))


def as_bag(bag) -> Bag:
    """`bag` itself if it is an opened Bag, else the bag at that path, opened."""
    return bag if isinstance(bag, Bag) else open_bag(bag)


def file_messages(scan: _FileScan, wanted: Callable[[Channel], bool] | None = None
                  ) -> Iterator[tuple[Channel, Message]]:
    """The messages of one file of an opened bag (`bag.files`) that open_bag read, with
    their channels, in file order: what reindex copies. `wanted(channel)` filters."""
    if scan.messages == 0:
        return
    if scan.index is None:
        for record in _records(_FileScan(scan.path, scan.size), limit_messages=scan.messages):
            if isinstance(record, Message):
                channel = scan.channels.get(record.channel_id)
                if channel is not None and (wanted is None or wanted(channel)):
                    yield channel, record
        return
    with open(scan.path, 'rb') as file:
        for chunk in scan.index.chunks:
            if chunk.chunk_start_offset in scan.bad_chunks:
                continue
            if wanted is not None and chunk.message_index_offsets and not any(
                    wanted(scan.channels[i]) for i in chunk.message_index_offsets
                    if i in scan.channels):
                continue
            try:
                records = _chunk_records(file, chunk)
            except Exception as error:  # noqa: BLE001 (it read a moment ago)
                raise BagError(f'{scan.path}: the chunk at byte {chunk.chunk_start_offset} '
                               f'no longer reads ({error}): has the file changed?') from None
            for record in records:
                if isinstance(record, Message):
                    channel = scan.channels.get(record.channel_id)
                    if channel is not None and (wanted is None or wanted(channel)):
                        yield channel, record


def iter_messages(bag, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """The bag's messages (topic, type, log_time_ns, CDR bytes), in file order."""
    bag = as_bag(bag)
    wanted_topics = None if topics is None else set(topics)
    for scan in bag.files:
        checked: dict[int, bool] = {}

        def wanted(channel: Channel, scan=scan, checked=checked) -> bool:
            keep = checked.get(channel.id)
            if keep is None:
                keep = wanted_topics is None or channel.topic in wanted_topics
                if keep and channel.message_encoding != MESSAGE_ENCODING:
                    raise BagError(f'{scan.path}: topic {channel.topic} is encoded as '
                                   f'{channel.message_encoding!r}, not {MESSAGE_ENCODING!r}')
                checked[channel.id] = keep
            return keep

        kinds: dict[int, tuple[str, str]] = {}  # channel id -> (type, definition): once
        for channel, message in file_messages(scan, wanted):
            kind = kinds.get(channel.id)
            if kind is None:
                schema = scan.schemas.get(channel.schema_id)
                kind = kinds[channel.id] = ('', '') if schema is None else (
                    schema.name, _definition_text(schema))
            yield RawMessage(channel.topic, kind[0], message.log_time, message.data, kind[1])


def deserialize(type_name: str, data: bytes, definition: str = ''):
    """One CDR message of type 'pkg/msg/Type' as its Python message object.

    A message recorded with another definition of its type than this version's (a bag
    of an older eyerobot: a field since added) is decoded with the bag's own
    `definition` (rosbags), as an object with the fields it had."""
    from rclpy.serialization import deserialize_message
    try:
        cls = message_class(type_name)
    except UnknownMessageType as error:
        raise BagError(str(error)) from None
    try:
        return deserialize_message(data, cls)
    except Exception as error:  # noqa: BLE001 (rclpy raises bare RuntimeErrors)
        if definition and definition != _current_definition(type_name):
            return _decode_as_recorded(type_name, data, definition)
        raise BagError(f'cannot decode a {type_name} message: {error}') from None


def decode(raw: RawMessage):
    """A recorded message as its Python message object (deserialize, with its
    definition)."""
    return deserialize(raw.type, raw.data, raw.definition)


def _definition_text(schema) -> str:
    try:
        return schema.data.decode('utf-8') if schema.encoding == 'ros2msg' else ''
    except UnicodeDecodeError:
        return ''


@functools.lru_cache(maxsize=64)
def _current_definition(type_name: str) -> str:
    from eyerobot_common.definitions import DefinitionError, message_definition
    try:
        return message_definition(type_name)
    except DefinitionError:
        return ''


@functools.lru_cache(maxsize=16)
def _recorded_typestore(type_name: str, definition: str):
    """A rosbags typestore of the types a bag's ros2msg `definition` of `type_name`
    defines (the type, then each `MSG: pkg/Type` it depends on)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.EMPTY)
    parts = re.split(r'^=+\s*\nMSG: (\S+)\s*\n', definition, flags=re.MULTILINE)
    types = dict(get_types_from_msg(parts[0], type_name))
    for name, text in zip(parts[1::2], parts[2::2], strict=True):
        package, _, leaf = name.partition('/')
        full = name if leaf.startswith('msg/') else f'{package}/msg/{leaf}'
        types.update(get_types_from_msg(text, full))
    store.register(types)
    return store


def _decode_as_recorded(type_name: str, data: bytes, definition: str):
    try:
        return _recorded_typestore(type_name, definition).deserialize_cdr(data, type_name)
    except Exception as error:  # noqa: BLE001 (rosbags raises several kinds on junk)
        raise BagError(f'cannot decode a {type_name} message, neither with this version\'s '
                       f'definition of it nor with the one the bag holds: {error}') from None


def read_messages(bag, topics: Iterable[str] | None = None):
    """Like iter_messages, with the message decoded: (topic, type, log_time_ns, message)."""
    for raw in iter_messages(bag, topics):
        yield raw.topic, raw.type, raw.log_time_ns, decode(raw)




def header_stamps_ns(datas: list[bytes], type_name: str) -> np.ndarray:
    """header.stamp [ns] (N,) of CDR messages whose first field is a std_msgs/Header.

    In little-endian CDR the stamp's sec (int32) and nanosec (uint32) follow the 4-byte
    encapsulation header, so they are read straight from the bytes; any other message is
    decoded with rclpy.
    """
    out = np.empty(len(datas), dtype=np.int64)
    for i, data in enumerate(datas):
        if data[:2] == _CDR_LE and len(data) >= 12:
            sec, nanosec = np.frombuffer(data, dtype='<i4', count=1, offset=4)[0], \
                np.frombuffer(data, dtype='<u4', count=1, offset=8)[0]
        else:
            stamp = deserialize(type_name, data).header.stamp
            sec, nanosec = stamp.sec, stamp.nanosec
        out[i] = int(sec) * 1_000_000_000 + int(nanosec)
    return out


def pose_arrays(datas: list[bytes], type_name: str = _POSE_STAMPED):
    """Positions (N, 3) and orientations (x, y, z, w) (N, 4) of CDR PoseStamped messages.

    A little-endian PoseStamped ends with its 7 float64, so they are read straight
    from the bytes; any other message is decoded with rclpy.
    """
    out = np.empty((len(datas), 7))
    fast = [i for i, d in enumerate(datas) if d[:2] == _CDR_LE and len(d) >= 16 + _POSE_BYTES]
    if type_name == _POSE_STAMPED and fast:
        out[fast] = np.frombuffer(b''.join(datas[i][-_POSE_BYTES:] for i in fast),
                                  dtype='<f8').reshape(-1, 7)
        rest = sorted(set(range(len(datas))) - set(fast))
    else:
        rest = range(len(datas))
    for i in rest:
        pose = deserialize(type_name, datas[i])
        pose = getattr(pose, 'pose', pose)
        p, o = pose.position, pose.orientation
        out[i] = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    return out[:, :3], out[:, 3:]
