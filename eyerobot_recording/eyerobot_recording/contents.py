"""What is in a bag: its summary (`info`) and one topic as CSV (`export_csv`)."""

import array
import contextlib
import csv
import datetime
from pathlib import Path
from typing import TextIO

import numpy as np

from .bag_format import BagError
from .reader import as_bag, read_messages


def info(bag) -> dict:
    """What is in the bag: topics (type, count, rate), time span, size, recovery."""
    bag = as_bag(bag)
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


def export_csv(bag, topic: str, csv_file: str | Path | TextIO) -> int:
    """Write one topic as CSV: log_time_ns, then the flattened fields (the union over
    the messages, in field order), into `csv_file`, a path or an open text file (such as
    sys.stdout). Returns the number of rows."""
    bag = as_bag(bag)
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
    with (contextlib.nullcontext(csv_file) if hasattr(csv_file, 'write') else
          open(csv_file, 'w', newline='', encoding='utf-8')) as file:
        writer = csv.DictWriter(file, fieldnames=columns, restval='', extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    return len(rows)
