"""The bag format: rosbag2 (Jazzy) with its MCAP storage, as writer.py writes it.

A bag is a directory `<name>/` holding `<name>_0.mcap` and `metadata.yaml`
(rosbag2 bag format version 9). In the MCAP file: profile `ros2`; one schema per
message type, encoding `ros2msg`, whose data is the type's .msg text followed by
each dependency's text, depth-first and once each, each after a line of 80 '='
and a line `MSG: pkg/msg/Type`; message encoding `cdr`; per channel the metadata
`offered_qos_profiles` (YAML) and `topic_type_hash` (RIHS01_...). Messages are
the CDR bytes as they arrived; log time = receive time. Chunks are zstd
compressed, and `flush()` finishes the open chunk so that a killed writer loses
only what came after the last flush. The same QoS text goes to the channel and to
metadata.yaml (rosbags matches them and reads nothing from a mismatch).
"""

import os
import re
from pathlib import Path

BAG_VERSION = 9
ROS_DISTRO = 'jazzy'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
DELIMITER = '=' * 80
RECORDER_METADATA = 'eyerobot_recorder'  # MCAP metadata record: counts and drops
_BUILTIN_TYPES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                  'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


class BagError(ValueError):
    """A bag that cannot be written or read, with the reason."""


def share_directories() -> list[Path]:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [Path(p) / 'share' for p in prefixes]


def msg_file(type_name: str) -> Path:
    """The .msg file of `pkg/msg/Type` in the ament prefixes."""
    package, kind, name = type_name.split('/')
    for share in share_directories():
        path = share / package / kind / f'{name}.{kind}'
        if path.is_file():
            return path
    raise BagError(f'no definition of {type_name} found under AMENT_PREFIX_PATH')


def _dependencies(text: str, package: str) -> list[str]:
    found = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = re.split(r'\s+', line)[0]
        if '=' in line[len(field_type):]:
            continue  # a constant, 'type NAME=value'
        base = re.sub(r'\[.*\]$', '', field_type)
        base = re.sub(r'<=\d+$', '', base)
        if base in _BUILTIN_TYPES:
            continue
        if base == 'Header':
            base = 'std_msgs/Header'
        parts = base.split('/')
        full = f'{parts[0]}/msg/{parts[1]}' if len(parts) == 2 else \
            base if len(parts) == 3 else f'{package}/msg/{base}'
        found.append(full)
    return found


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of `pkg/msg/Type`: its .msg, then its dependencies."""
    root = msg_file(type_name).read_text(encoding='utf-8')
    parts, seen = [root.rstrip('\n')], {type_name}

    def visit(name: str, text: str) -> None:
        for dependency in _dependencies(text, name.split('/')[0]):
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_text = msg_file(dependency).read_text(encoding='utf-8')
            parts.append(f'{DELIMITER}\nMSG: {dependency}\n{dep_text.rstrip(chr(10))}')
            visit(dependency, dep_text)

    visit(type_name, root)
    return '\n'.join(parts) + '\n'
