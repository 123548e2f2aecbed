"""The ros2msg schemas a bag carries are the ones rosbag2 (Jazzy) writes, worked out here
by hand from its rules (rosbag2_cpp, local_message_definition_source.cpp): the type's .msg
text as it is; then each type its fields use, named as the field spells it (`pkg/Type`; a
same-package `Type` as `pkg/Type`), sorted by name, once each, depth first, each after
'\\n', a line of 80 '=' and a line `MSG: <name>`."""

import pytest

from eyerobot_common.definitions import (
    DefinitionError,
    message_definition,
    msg_file,
    service_definitions,
)

LINE = '=' * 80


def text(type_name: str) -> str:
    return msg_file(type_name).read_text(encoding='utf-8')


def dependency(name: str, type_name: str) -> str:
    return f'\n{LINE}\nMSG: {name}\n' + text(type_name)


def test_pose_stamped_as_rosbag2_writes_it():
    # PoseStamped: "std_msgs/Header header", "Pose pose" (same package): sorted,
    # geometry_msgs/Pose comes first, its Point and Quaternion right after it; then
    # std_msgs/Header and its builtin_interfaces/Time.
    assert message_definition('geometry_msgs/msg/PoseStamped') == (
        text('geometry_msgs/msg/PoseStamped')
        + dependency('geometry_msgs/Pose', 'geometry_msgs/msg/Pose')
        + dependency('geometry_msgs/Point', 'geometry_msgs/msg/Point')
        + dependency('geometry_msgs/Quaternion', 'geometry_msgs/msg/Quaternion')
        + dependency('std_msgs/Header', 'std_msgs/msg/Header')
        + dependency('builtin_interfaces/Time', 'builtin_interfaces/msg/Time'))


def test_a_type_met_twice_is_given_once():
    # Path: "std_msgs/Header header", "geometry_msgs/PoseStamped[] poses"; PoseStamped's
    # own Header (and Time) were given already.
    assert message_definition('nav_msgs/msg/Path') == (
        text('nav_msgs/msg/Path')
        + dependency('geometry_msgs/PoseStamped', 'geometry_msgs/msg/PoseStamped')
        + dependency('geometry_msgs/Pose', 'geometry_msgs/msg/Pose')
        + dependency('geometry_msgs/Point', 'geometry_msgs/msg/Point')
        + dependency('geometry_msgs/Quaternion', 'geometry_msgs/msg/Quaternion')
        + dependency('std_msgs/Header', 'std_msgs/msg/Header')
        + dependency('builtin_interfaces/Time', 'builtin_interfaces/msg/Time'))


def test_constants_and_comments_name_no_type():
    # ControllerStatus: constants ("uint8 IDLE = 0") and comment lines; one header.
    assert message_definition('eyerobot_msgs/msg/ControllerStatus') == (
        text('eyerobot_msgs/msg/ControllerStatus')
        + dependency('std_msgs/Header', 'std_msgs/msg/Header')
        + dependency('builtin_interfaces/Time', 'builtin_interfaces/msg/Time'))


def test_a_type_without_fields_of_other_types_is_its_text():
    assert message_definition('builtin_interfaces/msg/Time') == \
        text('builtin_interfaces/msg/Time')


def test_an_unknown_type_is_refused_with_its_name():
    with pytest.raises(DefinitionError, match='no definition of nope_msgs/msg/Nothing'):
        message_definition('nope_msgs/msg/Nothing')


def test_a_services_request_and_response_each_with_its_dependencies():
    srv = text('eyerobot_msgs/srv/EnterEye')
    request, response = srv.split('---\n')
    assert service_definitions('eyerobot_msgs/srv/EnterEye') == (
        request + dependency('geometry_msgs/Point', 'geometry_msgs/msg/Point'), response)
