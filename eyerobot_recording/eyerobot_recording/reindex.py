"""Repairing a bag: every readable message into a complete MCAP with its index and a
correct metadata.yaml (`eyerobot-bag reindex`).

`reindex(bag)` reads what open_bag reads and writes it with writer.BagWriter into a new
bag directory (by default `<BAG>-reindexed/` next to it): the same schemas, channels and
metadata records, the messages unchanged, and metadata.yaml with the counts. The original
is never touched; a bag with nothing to repair is left alone unless `force`.
docs/guides/recording.md.
"""

import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

from .bag_format import BagError
from .reader import Bag, _FileScan, file_messages, open_bag
from .writer import BagWriter

SUFFIX = '-reindexed'


@dataclass(frozen=True)
class Reindexed:
    """What reindex() did: `output` None if there was nothing to repair."""

    source: Bag
    output: Path | None
    messages: int = 0
    reasons: tuple[str, ...] = ()   # why the bag needed repair


def default_output(path: str | Path) -> Path:
    """Where reindex puts the repaired bag of `path` by default."""
    path = Path(path)
    if path.name == 'metadata.yaml':
        path = path.parent
    if path.is_dir():
        return path.with_name(path.name + SUFFIX)
    return path.with_name(path.stem + SUFFIX)


def repair_reasons(bag: Bag) -> list[str]:
    """Why `bag` needs repair: its problems, files without an index, a missing or
    wrong metadata.yaml (a bag directory only); [] if nothing."""
    reasons = list(bag.problems)
    reasons += [f'{scan.path}: no chunk index (no summary)' for scan in bag.files
                if scan.complete and scan.index is None]
    directory = bag.path.parent if bag.path.name == 'metadata.yaml' else bag.path
    if directory.is_dir():
        reasons += _metadata_reasons(directory, bag)
    return reasons


def _metadata_reasons(directory: Path, bag: Bag) -> list[str]:
    path = directory / 'metadata.yaml'
    try:
        info = yaml.safe_load(path.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        listed = int(info['message_count'])
        topics = {t['topic_metadata']['name']: int(t['message_count'])
                  for t in info['topics_with_message_count']}
    except OSError:
        return [f'{path}: missing']
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        return [f'{path}: not a rosbag2 metadata file']
    counts = {name: topic.count for name, topic in bag.topics.items()}
    if listed != bag.message_count or topics != counts:
        return [f'{path}: lists {listed} messages, the files hold {bag.message_count}'
                + ('' if listed != bag.message_count else ' (the topics differ)')]
    return []


def reindex(path: str | Path, output: str | Path | None = None,
            force: bool = False) -> Reindexed:
    """Write the readable messages of the bag at `path` into a complete bag at `output`
    (default: default_output(path)); see the module docstring. BagError for a bag that
    cannot be read at all or an output that exists."""
    source = open_bag(path)
    reasons = repair_reasons(source)
    if not reasons and not force:
        return Reindexed(source, None)
    output = default_output(path) if output is None else Path(output)
    if output.exists():
        raise BagError(f'{output} exists: the repaired bag is not written over anything '
                       '(remove it, or choose another with -o)')
    topics = _topics(source)
    writer = BagWriter(output)
    count = 0
    try:
        for name, (scan, channel) in topics.items():
            schema = scan.schemas.get(channel.schema_id)
            writer.add_recorded_topic(
                name, schema.name if schema else '', schema.encoding if schema else '',
                schema.data if schema else None, dict(channel.metadata),
                channel.message_encoding)
        for scan in source.files:
            for channel, message in file_messages(scan):
                writer.write(channel.topic, message.data, message.log_time,
                             message.publish_time, message.sequence)
                count += 1
        for scan in source.files:
            for record in scan.metadata_records:
                writer.add_metadata(record.name, record.metadata)
    except BaseException:  # no half-written bag is left behind (it did not exist before)
        writer.close()
        shutil.rmtree(output, ignore_errors=True)
        raise
    writer.close()
    return Reindexed(source, output, count, tuple(reasons))


def _topics(bag: Bag) -> dict[str, tuple[_FileScan, object]]:
    """Each topic's channel (and the file it is from), in order of the channel ids;
    BagError if two files define a topic differently."""
    topics: dict[str, tuple[_FileScan, object]] = {}
    for scan in bag.files:
        for channel in sorted(scan.channels.values(), key=lambda c: c.id):
            seen = topics.get(channel.topic)
            if seen is None:
                topics[channel.topic] = (scan, channel)
            elif _definition(*seen) != _definition(scan, channel):
                raise BagError(f'{channel.topic}: {seen[0].path} and {scan.path} record it '
                               'with different types or metadata; cannot be one bag')
    return topics


def _definition(scan: _FileScan, channel) -> tuple:
    schema = scan.schemas.get(channel.schema_id)
    return (channel.message_encoding, dict(channel.metadata),
            None if schema is None else (schema.name, schema.encoding, schema.data))
