"""The ros2msg definition of a message type, as rosbag2 (Jazzy) writes it into a bag's
schema and as Foxglove reads it from bags and from the live bridge (one text for both):
the type's .msg file as it is, then each dependency not given yet, depth first, sorted
by name, each after '\n', a line of 80 '=' and a line `MSG: pkg/Type` (the name as the
field spells it: Foxglove's decoders look the types up by that name). The .msg files
come from the ament prefixes (AMENT_PREFIX_PATH)."""

import os
import re
from pathlib import Path

DELIMITER = '=' * 80
_BUILTIN_TYPES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                  'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


class DefinitionError(ValueError):
    """A type whose definition cannot be found or understood, with the reason."""


def share_directories() -> list[Path]:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [Path(p) / 'share' for p in prefixes]


def msg_file(type_name: str) -> Path:
    """The .msg file of `pkg/msg/Type` (or the .srv file of `pkg/srv/Type`) in the
    ament prefixes."""
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts):
        raise DefinitionError(f'type name {type_name!r} is not pkg/msg/Type or pkg/srv/Type')
    package, kind, name = parts
    for share in share_directories():
        path = share / package / kind / f'{name}.{kind}'
        if path.is_file():
            return path
    raise DefinitionError(f'no definition of {type_name} found under AMENT_PREFIX_PATH')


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
    raise DefinitionError(f'message type name {name!r} not understood')


def _with_dependencies(text: str, package: str) -> str:
    """`text` (a .msg of `package`), then each type it uses not given yet, depth first:
    '\n', a line of 80 '=', a line `MSG: pkg/Type` (the name as the field spells it)
    and that type's text with its own dependencies after it."""
    seen: set[str] = set()

    def full_text(text: str, package: str) -> str:
        result = text
        for dependency in _dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                dependency_text = msg_file(_definition_type(dependency)).read_text(
                    encoding='utf-8')
                result += f'\n{DELIMITER}\nMSG: {dependency}\n' + \
                    full_text(dependency_text, dependency.split('/')[0])
        return result

    return full_text(text, package)


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of `pkg/msg/Type`, as rosbag2 (Jazzy) writes it: the
    .msg file's text as it is, then its dependencies (_with_dependencies)."""
    text = msg_file(type_name).read_text(encoding='utf-8')
    return _with_dependencies(text, type_name.split('/')[0])


def service_definitions(type_name: str) -> tuple[str, str]:
    """The ros2msg schema texts of the request and the response of `pkg/srv/Type`: each
    part of the .srv (split at its line '---'), then its dependencies, as for a
    message (Foxglove's service calls take them so)."""
    text = msg_file(type_name).read_text(encoding='utf-8')
    parts = re.split(r'^---[ \t]*$\n?', text, flags=re.MULTILINE)
    if len(parts) != 2:
        raise DefinitionError(f'{type_name}: a service needs one line "---" between its '
                              f'request and its response, found {len(parts) - 1}')
    package = type_name.split('/')[0]
    return tuple(_with_dependencies(part, package) for part in parts)
