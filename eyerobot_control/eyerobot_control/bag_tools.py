"""Reading and checking eyerobot bags: info, CSV export, the run report and its plot.

A bag is what the recorder writes (bag_format.BagWriter): a directory `<name>/`
with `<name>_0.mcap` (more files `<name>_1.mcap` ... are read in order) and
`metadata.yaml`; a bare .mcap file works as well. Every file is read as a stream
(mcap's StreamReader, chunk CRCs checked), never through its summary, so that a
file whose writer was killed (no footer, no summary, a torn last chunk) still
gives every record that is complete: reading stops at the damage, the bag is
marked `recovered` and `problems` says where the file ended and how many messages
were kept.

    bag = open_bag('runs/demo')           # BagError if there is nothing to read
    info(bag)                             # topics, counts, rates, duration, ...
    export_csv(bag, '/eyerobot/sim/tip_pose', 'tip.csv')
    report(bag)                           # the run's figures (see `report`)
    plot(bag, 'run.png')                  # planned vs true tip path, the errors

Every function taking `bag` also takes a path (str or Path) and opens it.
This module has no command-line code (that is bag_cli, `eyerobot-bag`).
"""

import array
import csv
import datetime
import functools
import importlib
import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from eyerobot_kinematics import graph

from .bag_format import MESSAGE_ENCODING, RECORDER_METADATA, BagError

_MAGIC = b'\x89MCAP0\r\n'


def _topic(spec: graph.TopicSpec) -> str:
    return spec.name if spec.name.startswith('/') else f'{graph.NAMESPACE}/{spec.name}'


PLANNED_PATH_TOPIC = _topic(graph.PLANNED_PATH)        # nav_msgs/Path
STATUS_TOPIC = _topic(graph.CONTROLLER_STATUS)         # eyerobot_msgs/ControllerStatus
SIM_TIP_TOPIC = _topic(graph.SIM_TIP_POSE)             # geometry_msgs/PoseStamped (truth)
MEASURED_CP_TOPIC = _topic(graph.MEASURED_CP)          # geometry_msgs/PoseStamped
SERVO_JP_TOPIC = _topic(graph.SERVO_JP)                # sensor_msgs/JointState

# Values of eyerobot_msgs/ControllerStatus and TaskDelta (the tests check they match).
TRACKING = 2
EVENT_REACHED = 1
SOURCE_PLANNER = 0

_POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
_CDR_LE = b'\x00\x01'
_POSE_BYTES = 7 * 8  # a PoseStamped's CDR ends with its 7 float64 (position, orientation)


# --------------------------------------------------------------------------- reading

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
                        'count': 0, 'first_ns': None, 'last_ns': None})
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


def _as_bag(bag) -> Bag:
    return bag if isinstance(bag, Bag) else open_bag(bag)


def iter_messages(bag, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """The bag's messages (topic, type, log_time_ns, CDR bytes), in file order."""
    bag = _as_bag(bag)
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


@functools.cache
def message_class(type_name: str):
    """The Python class of 'pkg/msg/Type' (BagError if it cannot be imported)."""
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts):
        raise BagError(f'cannot decode messages of type {type_name!r}: expected pkg/msg/Type')
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError) as error:
        raise BagError(f'cannot decode {type_name}: {error} (is its package installed?)') \
            from None


def deserialize(type_name: str, data: bytes):
    """One CDR message of type 'pkg/msg/Type' as its Python message object."""
    from rclpy.serialization import deserialize_message
    cls = message_class(type_name)
    try:
        return deserialize_message(data, cls)
    except Exception as error:  # noqa: BLE001 (rclpy raises bare RuntimeErrors)
        raise BagError(f'cannot decode a {type_name} message: {error}') from None


def read_messages(bag, topics: Iterable[str] | None = None):
    """Like iter_messages, with the message decoded: (topic, type, log_time_ns, message)."""
    for raw in iter_messages(bag, topics):
        yield raw.topic, raw.type, raw.log_time_ns, deserialize(raw.type, raw.data)


def info(bag) -> dict:
    """What is in the bag: topics (type, count, rate), time span, size, recovery."""
    bag = _as_bag(bag)
    start, end = bag.start_ns, bag.end_ns
    return {
        'path': str(bag.path),
        'files': [str(f.path) for f in bag.files],
        'file_size_bytes': bag.size_bytes,
        'start_time_ns': start,
        'start_time': None if start is None else datetime.datetime.fromtimestamp(
            start / 1e9, datetime.UTC).isoformat(timespec='microseconds'),
        'duration_s': None if start is None else (end - start) * 1e-9,
        'message_count': bag.message_count,
        'topics': {t.name: {'type': t.type, 'count': t.count, 'rate_hz': t.rate_hz}
                   for t in bag.topics.values()},
        'recovered': bag.recovered,
        'problems': bag.problems,
        'recorder_metadata': bag.recorder_metadata,
    }


# --------------------------------------------------------------------------- CSV

def _scalar(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes) and len(value) == 1:  # a `byte` field
        return value[0]
    return value


def _flatten_into(out: dict, prefix: str, value) -> None:
    if hasattr(value, 'get_fields_and_field_types'):
        for name in value.get_fields_and_field_types():
            _flatten_into(out, f'{prefix}{name}.', getattr(value, name))
        return
    key = prefix[:-1]
    if isinstance(value, (list, tuple, array.array, np.ndarray, bytes, bytearray)) and not (
            isinstance(value, bytes) and len(value) == 1):
        for i, item in enumerate(value):
            _flatten_into(out, f'{key}.{i}.', item)
        return
    out[key] = _scalar(value)


def flatten(message) -> dict:
    """A message's fields as {dotted name: scalar}: header.stamp.sec, position.x,
    name.0, poses.3.pose.position.x, ... (arrays get one entry per element)."""
    out: dict = {}
    _flatten_into(out, '', message)
    return out


def _merge_keys(order: list[str], known: set[str], keys: list[str]) -> None:
    """Add the new ones of `keys` to `order`, each right after the key before it in
    `keys` (so a longer array's name.3 lands after name.2, not at the end)."""
    previous = None
    for key in keys:
        if key not in known:
            known.add(key)
            if previous is None:
                order.insert(0, key)
            elif order[-1] == previous:
                order.append(key)
            else:
                order.insert(order.index(previous) + 1, key)
        previous = key


def export_csv(bag, topic: str, csv_path: str | Path) -> int:
    """Write one topic as CSV: log_time_ns, then the flattened fields (the union over
    the messages, in field order). Returns the number of rows."""
    bag = _as_bag(bag)
    if topic not in bag.topics:
        listed = ', '.join(bag.topics) or 'none'
        raise BagError(f'no topic {topic!r} in {bag.path}; its topics: {listed}')
    rows, order, known = [], [], set()
    for _, _, log_time, message in read_messages(bag, [topic]):
        row = flatten(message)
        _merge_keys(order, known, list(row))
        row['log_time_ns'] = log_time
        rows.append(row)
    columns = ['log_time_ns'] + [k for k in order if k != 'log_time_ns']
    with open(csv_path, 'w', newline='', encoding='utf-8') as file:
        writer = csv.DictWriter(file, fieldnames=columns, restval='', extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    return len(rows)


# --------------------------------------------------------------------------- geometry

def polyline_distance(points, vertices) -> np.ndarray:
    """Distance [m] of each point (N, 3) to the polyline through vertices (M, 3): the
    nearest point on any of its segments (M == 1: the distance to that vertex).

    Exact (the per-segment formula) but pruned: segments are grouped, each group in a
    bounding ball; a point is measured against a group only if the ball comes closer
    than the best distance found so far, so 100,000 points against thousands of
    segments take a fraction of a second.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(V) == 0:
        raise ValueError('polyline_distance needs at least one vertex')
    if len(V) == 1 or len(P) == 0:
        return np.linalg.norm(P - V[0], axis=-1)
    A, D = V[:-1], np.diff(V, axis=0)
    m = len(A)
    K = max(1, math.isqrt(m - 1) + 1)                 # segments per group
    G = -(-m // K)                                   # groups
    pad = G * K - m                                  # repeat the last segment to fill
    A = np.concatenate([A, np.repeat(A[-1:], pad, 0)])
    D = np.concatenate([D, np.repeat(D[-1:], pad, 0)])
    L2 = np.einsum('ij,ij->i', D, D)
    inv = np.divide(1.0, L2, out=np.zeros_like(L2), where=L2 > 0)
    gA, gD, ginv = A.reshape(G, K, 3), D.reshape(G, K, 3), inv.reshape(G, K)
    ends = np.concatenate([gA, gA[:, -1:] + gD[:, -1:]], axis=1)   # (G, K+1, 3) vertices
    centre = 0.5 * (ends.min(axis=1) + ends.max(axis=1))
    radius = np.linalg.norm(ends - centre[:, None], axis=-1).max(axis=1)
    slack = 1e-12  # [m], far above the rounding of the bounds (coordinates ~0.1 m)

    def to_groups(p, groups):
        """Distances (n,) of points p (n, 3) to the groups' segments (groups: (n,))."""
        w = p[:, None, :] - gA[groups]
        d = gD[groups]
        t = np.clip(np.einsum('nkj,nkj->nk', w, d) * ginv[groups], 0.0, 1.0)
        r = w - t[..., None] * d
        return np.sqrt(np.einsum('nkj,nkj->nk', r, r).min(axis=1))

    out = np.empty(len(P))
    block = max(1, (1 << 18) // max(G, K))
    for s in range(0, len(P), block):
        p = P[s:s + block]
        centre_distance = np.linalg.norm(p[:, None, :] - centre[None], axis=-1)   # (n, G)
        lower = np.maximum(centre_distance - radius[None], 0.0)
        first = np.argmin(centre_distance - radius[None], axis=1)
        best = to_groups(p, first)
        lower[np.arange(len(p)), first] = np.inf
        rows, groups = np.nonzero(lower <= best[:, None] + slack)
        for r0 in range(0, len(rows), block):
            rr, gg = rows[r0:r0 + block], groups[r0:r0 + block]
            np.minimum.at(best, rr, to_groups(p[rr], gg))
        out[s:s + block] = best
    return out


def needle_axes(quaternions) -> np.ndarray:
    """The z axes (N, 3) of orientations (x, y, z, w) (N, 4), normalised first (a zero
    quaternion gives NaN)."""
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    with np.errstate(invalid='ignore', divide='ignore'):
        x, y, z, w = np.moveaxis(np.where(norm > 0, q / norm, np.nan), -1, 0)
    return np.stack([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)], -1)


def line_distance(point, positions, quaternions) -> np.ndarray:
    """Distance [m] of `point` (3,) to each needle line position + t * z axis (N,)."""
    axes = needle_axes(quaternions)
    offset = np.asarray(point, dtype=np.float64) - np.asarray(positions).reshape(-1, 3)
    cross = np.cross(offset, axes)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.linalg.norm(cross, axis=-1) / np.linalg.norm(axes, axis=-1)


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


# --------------------------------------------------------------------------- analysis

@dataclass
class Analysis:
    """What report() and plot() are computed from (one read of the bag)."""

    start_ns: int | None
    end_ns: int | None
    planned: np.ndarray | None          # (M, 3) poses of the last planned_path [m]
    reached: int                        # distinct planner samples reached
    tip_topic: str | None               # sim/tip_pose, else measured_cp, else None
    pose_ns: np.ndarray                 # (N,) log times of the tip poses, sorted
    positions: np.ndarray               # (N, 3) [m]
    quaternions: np.ndarray             # (N, 4) (x, y, z, w)
    tracking: np.ndarray                # (N,) the last status before it was TRACKING
    tip_error: np.ndarray               # (N,) to the planned polyline [m]; NaN: not tracking
    rcm_error: np.ndarray               # (N,) RCM to the needle line [m]; NaN: not tracking
    status_count: int
    servo_count: int
    servo_span_s: float
    missing: list[str]                  # topics the figures needed and the bag lacks


def analyse(bag, scene=None) -> Analysis:
    """Read what report() and plot() need: the plan, the statuses, the tip poses."""
    bag = _as_bag(bag)
    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    present = {name for name, t in bag.topics.items() if t.count > 0}
    tip_topic = SIM_TIP_TOPIC if SIM_TIP_TOPIC in present else (
        MEASURED_CP_TOPIC if MEASURED_CP_TOPIC in present else None)
    last_path: RawMessage | None = None
    status_ns, status_state, reached, first_reached_ns = [], [], set(), None
    pose_ns, pose_data = [], []
    wanted = [PLANNED_PATH_TOPIC, STATUS_TOPIC] + ([tip_topic] if tip_topic else [])
    for raw in iter_messages(bag, wanted):
        if raw.topic == tip_topic:
            pose_ns.append(raw.log_time_ns)
            pose_data.append(raw.data)
        elif raw.topic == STATUS_TOPIC:
            status = deserialize(raw.type, raw.data)
            status_ns.append(raw.log_time_ns)
            status_state.append(status.state)
            if status.event == EVENT_REACHED and status.event_source == SOURCE_PLANNER:
                reached.add(status.event_index)
                if status.event_index == 0 and (first_reached_ns is None
                                                or raw.log_time_ns < first_reached_ns):
                    first_reached_ns = raw.log_time_ns
        elif raw.topic == PLANNED_PATH_TOPIC and (
                last_path is None or raw.log_time_ns >= last_path.log_time_ns):
            last_path = raw

    planned = None
    if last_path is not None:
        path = deserialize(last_path.type, last_path.data)
        planned = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                            for p in path.poses], dtype=np.float64).reshape(-1, 3)

    order = np.argsort(np.asarray(pose_ns, dtype=np.int64), kind='stable')
    pose_ns_array = np.asarray(pose_ns, dtype=np.int64)[order]
    positions, quaternions = pose_arrays(pose_data, bag.topics[tip_topic].type) \
        if tip_topic else (np.empty((0, 3)), np.empty((0, 4)))
    positions, quaternions = positions[order], quaternions[order]

    s_order = np.argsort(np.asarray(status_ns, dtype=np.int64), kind='stable')
    s_ns = np.asarray(status_ns, dtype=np.int64)[s_order]
    s_state = np.asarray(status_state, dtype=np.int64)[s_order]
    last = np.searchsorted(s_ns, pose_ns_array, side='right') - 1   # status at or before
    tracking = (last >= 0) & (s_state[np.maximum(last, 0)] == TRACKING) if len(s_ns) else \
        np.zeros(len(pose_ns_array), dtype=bool)

    # The tip is on the path from the moment sample 0 is reached: before that it comes
    # from the entry point, which is not on the path.
    on_path = tracking & (pose_ns_array >= (first_reached_ns if first_reached_ns is not None
                                            else np.iinfo(np.int64).max))
    tip_error = np.full(len(pose_ns_array), np.nan)
    rcm_error = np.full(len(pose_ns_array), np.nan)
    if tracking.any():
        if planned is not None and len(planned) and on_path.any():
            tip_error[on_path] = polyline_distance(positions[on_path], planned)
        rcm_error[tracking] = line_distance(scene.rcm_point, positions[tracking],
                                            quaternions[tracking])

    missing = [t for t in (PLANNED_PATH_TOPIC, STATUS_TOPIC) if t not in present]
    if tip_topic is None:
        missing.append(f'{SIM_TIP_TOPIC} (or {MEASURED_CP_TOPIC})')
    if SERVO_JP_TOPIC not in present:
        missing.append(SERVO_JP_TOPIC)
    servo = bag.topics.get(SERVO_JP_TOPIC)
    return Analysis(
        start_ns=bag.start_ns, end_ns=bag.end_ns, planned=planned, reached=len(reached),
        tip_topic=tip_topic, pose_ns=pose_ns_array, positions=positions,
        quaternions=quaternions, tracking=tracking, tip_error=tip_error, rcm_error=rcm_error,
        status_count=len(s_ns), servo_count=servo.count if servo else 0,
        servo_span_s=servo.span_s if servo else 0.0, missing=missing)


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def report(bag, scene=None) -> dict:
    """The run's figures (SI units; None where the bag cannot tell):

    samples_planned   poses in the last planned_path message (0 if none)
    samples_reached   distinct event_index of controller/status messages with
                      event == EVENT_REACHED and event_source == SOURCE_PLANNER
    tip_error_rms_m,  over the tip poses (sim/tip_pose, the truth; measured_cp if the
    tip_error_max_m   bag has no sim/tip_pose) logged while the controller was TRACKING
                      (the last status logged at or before the pose): the distance to
                      the nearest point of the last planned path's polyline
    rcm_error_max_m   over the same poses: the distance from scene.rcm_point to the
                      needle line, position + t * (z axis of the orientation)
    duration_s        log-time span of the whole bag
    control_rate_hz   servo_jp messages / their log-time span
    dropped_messages  the recorder metadata's 'dropped_total', if recorded

    `scene` defaults to eyerobot_kinematics.default_scene().
    """
    bag = _as_bag(bag)
    return _figures(bag, analyse(bag, scene))


def _figures(bag: Bag, run: Analysis) -> dict:
    tip, rcm = _finite(run.tip_error), _finite(run.rcm_error)
    dropped = (bag.recorder_metadata or {}).get('dropped_total')
    try:
        dropped = None if dropped is None else int(dropped)
    except ValueError:
        dropped = None
    return {
        'samples_planned': 0 if run.planned is None else len(run.planned),
        'samples_reached': run.reached,
        'tip_error_rms_m': float(np.sqrt(np.mean(tip * tip))) if len(tip) else None,
        'tip_error_max_m': float(tip.max()) if len(tip) else None,
        'rcm_error_max_m': float(rcm.max()) if len(rcm) else None,
        'duration_s': None if run.start_ns is None else (run.end_ns - run.start_ns) * 1e-9,
        'control_rate_hz': run.servo_count / run.servo_span_s if run.servo_span_s > 0
        else None,
        'dropped_messages': dropped,
    }


# --------------------------------------------------------------------------- plot

def _runs(mask: np.ndarray, values: np.ndarray) -> np.ndarray:
    """values with NaN where mask is False, so that a line breaks between the runs."""
    out = np.array(values, dtype=np.float64, copy=True)
    out[~mask] = np.nan
    return out


def _note(ax, lines: list[str]) -> None:
    ax.text(0.5, 0.5, '\n'.join(lines), transform=ax.transAxes, ha='center', va='center',
            fontsize=9.5, color='C3', linespacing=1.6)


def _summary_line(figures: dict) -> str:
    def value(key, unit, digits):
        v = figures[key]
        return 'n/a' if v is None else f'{v:.{digits}f} {unit}'
    dropped = figures['dropped_messages']
    return (f"duration {value('duration_s', 's', 3)}   samples reached "
            f"{figures['samples_reached']} of {figures['samples_planned']} planned   control "
            f"{value('control_rate_hz', 'Hz', 1)}   dropped "
            f"{'n/a' if dropped is None else dropped}")


def plot(bag, png_path: str | Path, scene=None) -> Path:
    """A PNG of the run: planned and tip path in the drawing plane [mm], then tip error
    and RCM error [um] against time [s] while TRACKING. Says on the figure what the bag
    lacks. Uses matplotlib's Agg canvas directly (no pyplot, no display)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    bag = _as_bag(bag)
    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    run = analyse(bag, scene)
    figures = _figures(bag, run)
    fig = Figure(figsize=(8.0, 10.5), dpi=110, layout='constrained')
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 1, height_ratios=[3.2, 1, 1])
    ax_path = fig.add_subplot(grid[0])
    ax_tip = fig.add_subplot(grid[1])
    ax_rcm = fig.add_subplot(grid[2], sharex=ax_tip)
    title = bag.path.name
    if bag.recovered:
        title += (f'  (recovered from a truncated or damaged file: {bag.message_count} '
                  'messages kept)')
    fig.suptitle(f'{title}\n{_summary_line(figures)}', fontsize=10.5)

    # The drawing plane. Only the plan and the tracked tip set the limits; the tip's
    # approach and holds are drawn but may leave the frame.
    tip_label = {SIM_TIP_TOPIC: 'true tip (sim/tip_pose)',
                 MEASURED_CP_TOPIC: 'measured tip (measured_cp)'}.get(run.tip_topic, 'tip')
    has_plan = run.planned is not None and len(run.planned) > 0
    if has_plan:
        xy = scene.base_to_plane(run.planned)[:, :2] * 1e3
        ax_path.plot(xy[:, 0], xy[:, 1], '-', color='C0', lw=2.4, alpha=0.5,
                     label=f'planned path ({len(xy)} samples)')
        ax_path.plot(xy[:1, 0], xy[:1, 1], 'o', color='C0', ms=6, label='first sample')
    if len(run.positions):
        tip_xy = scene.base_to_plane(run.positions)[:, :2] * 1e3
        tracked = run.tracking.any()
        if (~run.tracking).any():
            ax_path.plot(*_runs(~run.tracking, tip_xy).T, '-', color='0.6', lw=0.8,
                         label=f'{tip_label}, not tracking',
                         scalex=not (has_plan or tracked), scaley=not (has_plan or tracked))
        if tracked:
            ax_path.plot(*_runs(run.tracking, tip_xy).T, '-', color='C3', lw=0.9,
                         label=f'{tip_label}, tracking')
    path_missing = []
    if not has_plan:
        path_missing.append(f'no {PLANNED_PATH_TOPIC} in the bag')
    if run.tip_topic is None:
        path_missing.append(f'no {SIM_TIP_TOPIC} nor {MEASURED_CP_TOPIC} in the bag')
    if has_plan or len(run.positions):
        ax_path.set_aspect('equal', adjustable='datalim')
        ax_path.margins(0.08)
        ax_path.legend(loc='upper center', bbox_to_anchor=(0.5, -0.09), ncols=2, fontsize=8,
                       frameon=False)
        if path_missing:
            ax_path.set_title('; '.join(path_missing), fontsize=9, color='C3')
    else:
        ax_path.set_xticks([])
        ax_path.set_yticks([])
        _note(ax_path, ['nothing to draw in the drawing plane:'] + path_missing)
    ax_path.grid(True, alpha=0.3)
    ax_path.set_xlabel('drawing plane x [mm]')
    ax_path.set_ylabel('drawing plane y [mm]')

    # The errors against time.
    t = (run.pose_ns - (run.start_ns or 0)) * 1e-9
    for ax, values, name, colour in ((ax_tip, run.tip_error, 'tip error', 'C3'),
                                     (ax_rcm, run.rcm_error, 'RCM error', 'C2')):
        ax.grid(True, alpha=0.3)
        ax.set_ylabel(f'{name} [\u00b5m]')
        finite = _finite(values)
        if len(finite):
            ax.plot(t, values * 1e6, '-', color=colour, lw=0.9)
            rms = float(np.sqrt(np.mean(finite ** 2)))
            ax.set_title(f'{name} while tracking: rms {rms * 1e6:.3f} \u00b5m, max '
                         f'{finite.max() * 1e6:.3f} \u00b5m ({len(finite)} poses)', fontsize=9)
            ax.set_ylim(bottom=0)
            continue
        why = []
        if run.tip_topic is None:
            why.append(f'no {SIM_TIP_TOPIC} nor {MEASURED_CP_TOPIC}')
        if STATUS_TOPIC in run.missing:
            why.append(f'no {STATUS_TOPIC}: cannot tell when the controller was tracking')
        elif run.tip_topic and not run.tracking.any():
            why.append('no tip pose logged while the controller was TRACKING')
        if name == 'tip error' and not has_plan:
            why.append(f'no {PLANNED_PATH_TOPIC} to measure against')
        ax.set_yticks([])
        _note(ax, [f'no {name} to show:'] + (why or ['nothing to show']))
    if run.start_ns is not None:
        ax_tip.set_xlim(0, max((run.end_ns - run.start_ns) * 1e-9, 1e-9))
    ax_rcm.set_xlabel('time since the start of the bag [s]')
    png_path = Path(png_path)
    fig.savefig(png_path, format='png')
    return png_path
