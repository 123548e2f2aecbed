"""Reading eyerobot bags, with recovery of what a killed writer left.

A bag is what the recorder writes (eyerobot_recording.writer.BagWriter): a
directory `<name>/` with `<name>_0.mcap` (more files `<name>_1.mcap` ... are read
in order) and `metadata.yaml`; a bare .mcap file works as well. Every file is read
as a stream (mcap's StreamReader, chunk CRCs checked), never through its summary,
so that a file whose writer was killed (no footer, no summary, a torn last chunk)
still gives every record that is complete: reading stops at the damage, the bag is
marked `recovered` and `problems` says where the file ended and how many messages
were kept.

    bag = open_bag('runs/demo')           # BagError if there is nothing to read
    for topic, type_name, log_time_ns, message in read_messages(bag, [topic]): ...

Every function taking `bag` also takes a path (str or Path) and opens it.
"""

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from eyerobot_common.messages import UnknownMessageType, message_class

from .bag_format import MESSAGE_ENCODING, RECORDER_METADATA, BagError

_MAGIC = b'\x89MCAP0\r\n'
_POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
_CDR_LE = b'\x00\x01'
_POSE_BYTES = 7 * 8  # a PoseStamped's CDR ends with its 7 float64 (position, orientation)


class RawMessage(NamedTuple):
    """One message as recorded: CDR bytes, log time = receive time [ns]."""

    topic: str
    type: str          # 'pkg/msg/Type'
    log_time_ns: int
    data: bytes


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
class _FileScan:
    path: Path
    size: int
    messages: int = 0        # complete messages kept (iteration stops after as many)
    complete: bool = False   # read up to the footer without damage
    good_bytes: int = 0      # the complete records end here
    problem: str | None = None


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
        return [f.problem for f in self.files if f.problem]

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
    """The complete records of one file, in order; fills scan.complete / problem."""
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
                scan.problem = (f'{scan.path}: truncated (no MCAP footer: the writer did not '
                                f'close the file; killed?): the complete records end at byte '
                                f'{scan.good_bytes} of {scan.size}')
                return
            except Exception as error:  # noqa: BLE001 (any failure to parse is damage)
                reason = str(error) or type(error).__name__
                scan.problem = (f'{scan.path}: damaged after byte {scan.good_bytes} of '
                                f'{scan.size} ({reason}); reading stopped there')
                return
            scan.good_bytes = reader.offset
            if isinstance(record, Message):
                if limit_messages is not None and kept >= limit_messages:
                    return
                kept += 1
            yield record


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
        names = yaml.safe_load(text)['rosbag2_bagfile_information']['relative_file_paths']
        return [directory / str(name) for name in names]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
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


def open_bag(path: str | Path) -> Bag:
    """Open a bag directory or a bare .mcap file and read it once through.

    Raises BagError (with what is wrong) for a missing path, a directory without an
    .mcap file, an empty file, a file that is not MCAP, or a file that ends before
    its MCAP header. A truncated or damaged file is not an error: its complete
    records are kept, `recovered` is True and `problems` says what happened.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    files = _bag_files(path)
    scans, errors = [], []
    for file in files:
        try:
            scans.append(_FileScan(file, _check_start(file)))
        except BagError as error:  # in a split bag, one bad file (the last, killed) is
            if len(files) == 1:    # noted and the others are read
                raise
            errors.append(str(error))
            scans.append(_FileScan(file, file.stat().st_size if file.exists() else 0,
                                   problem=f'{error}; 0 messages recovered'))
    if len(errors) == len(files):
        raise BagError('; '.join(errors))
    topics: dict[str, dict] = {}
    metadata: dict[str, dict[str, str]] = {}
    for scan in scans:
        if scan.problem:
            continue
        schemas: dict[int, str] = {}
        channels: dict[int, dict] = {}
        header_seen = False
        records = _records(scan)
        for record in records:
            if isinstance(record, Message):
                entry = channels.get(record.channel_id)
                if entry is None:
                    scan.problem = (f'{scan.path}: damaged after byte {scan.good_bytes}: a '
                                    f'message on channel {record.channel_id}, which was never '
                                    'defined; reading stopped there')
                    break
                scan.messages += 1
                t = record.log_time
                entry['count'] += 1
                entry['first_ns'] = t if entry['first_ns'] is None else min(entry['first_ns'], t)
                entry['last_ns'] = t if entry['last_ns'] is None else max(entry['last_ns'], t)
            elif isinstance(record, Header):
                header_seen = True
            elif isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                if record.id not in channels:
                    channels[record.id] = topics.setdefault(record.topic, {
                        'name': record.topic, 'type': schemas.get(record.schema_id, ''),
                        'count': 0, 'first_ns': None, 'last_ns': None,
                        'qos_profiles': _qos_profiles(record.metadata),
                        'type_hash': str(record.metadata.get('topic_type_hash', ''))})
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
        records.close()
        if not header_seen:
            error = (f'{scan.path}: truncated before the end of its MCAP header '
                     f'({scan.size} bytes): nothing to recover')
            if len(files) == 1:
                raise BagError(error)
            scan.problem = error
            continue
        if not scan.complete:
            scan.problem = f'{scan.problem}; {scan.messages} messages recovered'
    return Bag(path=path, files=scans,
               topics={name: TopicInfo(**topics[name]) for name in sorted(topics)},
               metadata=metadata)


def _qos_profiles(channel_metadata: dict) -> tuple:
    """The publishers' QoS dicts of a channel's 'offered_qos_profiles' YAML; () if the
    channel has none or it cannot be read (a bag of another writer)."""
    try:
        profiles = yaml.safe_load(channel_metadata.get('offered_qos_profiles') or '[]')
    except yaml.YAMLError:
        return ()
    if not isinstance(profiles, list):
        return ()
    return tuple(p for p in profiles if isinstance(p, dict))


def as_bag(bag) -> Bag:
    """`bag` itself if it is an opened Bag, else the bag at that path, opened."""
    return bag if isinstance(bag, Bag) else open_bag(bag)


def iter_messages(bag, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """The bag's messages (topic, type, log_time_ns, CDR bytes), in file order."""
    bag = as_bag(bag)
    wanted = None if topics is None else set(topics)
    for scan in bag.files:
        if scan.messages == 0:
            continue
        probe = _FileScan(scan.path, scan.size)
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str] | None] = {}
        for record in _records(probe, limit_messages=scan.messages):
            if isinstance(record, Message):
                entry = channels.get(record.channel_id)
                if entry is not None:
                    yield RawMessage(entry[0], entry[1], record.log_time, record.data)
            elif isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel) and record.id not in channels:
                keep = wanted is None or record.topic in wanted
                if keep and record.message_encoding != MESSAGE_ENCODING:
                    raise BagError(f'{scan.path}: topic {record.topic} is encoded as '
                                   f'{record.message_encoding!r}, not {MESSAGE_ENCODING!r}')
                channels[record.id] = (record.topic, schemas.get(record.schema_id, '')) \
                    if keep else None


def deserialize(type_name: str, data: bytes):
    """One CDR message of type 'pkg/msg/Type' as its Python message object."""
    from rclpy.serialization import deserialize_message
    try:
        cls = message_class(type_name)
    except UnknownMessageType as error:
        raise BagError(str(error)) from None
    try:
        return deserialize_message(data, cls)
    except Exception as error:  # noqa: BLE001 (rclpy raises bare RuntimeErrors)
        raise BagError(f'cannot decode a {type_name} message: {error}') from None


def read_messages(bag, topics: Iterable[str] | None = None):
    """Like iter_messages, with the message decoded: (topic, type, log_time_ns, message)."""
    for raw in iter_messages(bag, topics):
        yield raw.topic, raw.type, raw.log_time_ns, deserialize(raw.type, raw.data)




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
