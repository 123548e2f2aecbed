"""The message classes by type name, as bags and the graph name them."""

import pytest
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.srv import GetParameters

from eyerobot_common.messages import UnknownMessageType, message_class


def test_a_type_name_gives_its_class():
    assert message_class('geometry_msgs/msg/PoseStamped') is PoseStamped
    assert message_class('rcl_interfaces/srv/GetParameters') is GetParameters


@pytest.mark.parametrize('name', [
    'PoseStamped', 'geometry_msgs/PoseStamped', 'geometry_msgs//PoseStamped',
    'nosuch_msgs/msg/Thing', 'geometry_msgs/msg/Nothing',
    # A bag's schema may name anything: none of these is a message (the player died of
    # 'os/path/join', a function), and none is imported for it.
    'os/path/join', 'geometry_msgs/msg/__name__', 'geometry_msgs/msg/_pose_stamped',
    'rclpy/node/Node',
])
def test_a_name_that_is_not_a_message_type_is_refused_with_it(name):
    with pytest.raises(UnknownMessageType) as refused:
        message_class(name)
    assert name in str(refused.value)
