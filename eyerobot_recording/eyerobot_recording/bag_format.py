"""The bag format: rosbag2 (Jazzy) with its MCAP storage, as writer.py writes it.

A bag is a directory `<name>/` holding `<name>_0.mcap` and `metadata.yaml`
(rosbag2 bag format version 9). In the MCAP file: profile `ros2`; one schema per
message type, encoding `ros2msg`, whose data is what rosbag2 writes: the type's
.msg text followed by each dependency's text, depth first, sorted by name and once
each, each after a line of 80 '=' and a line `MSG: pkg/Type` (the name as the
field spells it: Foxglove's decoders look the types up by that name); message
encoding `cdr`; per channel the metadata `offered_qos_profiles` (YAML) and
`topic_type_hash` (RIHS01_...). Messages are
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


# A field's type at the start of a line, as rosbag2 (Jazzy) finds dependencies
# (rosbag2_cpp, local_message_definition_source.cpp): `pkg/Type` in "pkg/Type[] name",
# `Type` in "Type name". Comment lines start with '#' and do not match; constants have
# a primitive type.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')


def _dependencies(text: str, package: str) -> list[str]:
    """The types `text` (a .msg of `package`) uses, as rosbag2 spells and orders them:
    `pkg/Type` as the field spells it (a same-package `Type` as `package/Type`), each
    once, sorted by name (rosbag2 keeps them in a std::set)."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _BUILTIN_TYPES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def _definition_type(name: str) -> str:
    """`pkg/msg/Type` for a dependency spelled `pkg/Type` (or already `pkg/msg/Type`)."""
    parts = name.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3:
        return name
    raise BagError(f'message type name {name!r} not understood')


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of `pkg/msg/Type`, as rosbag2 (Jazzy) writes it: the
    .msg file's text as it is, then each dependency not given yet, depth first, as
    '\n', a line of 80 '=', a line `MSG: pkg/Type` (the name as the field spells
    it) and that type's text with its own dependencies after it."""
    seen: set[str] = set()

    def full_text(name: str) -> str:
        text = msg_file(_definition_type(name)).read_text(encoding='utf-8')
        result = text
        for dependency in _dependencies(text, name.split('/')[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += f'\n{DELIMITER}\nMSG: {dependency}\n' + full_text(dependency)
        return result

    return full_text(type_name)
