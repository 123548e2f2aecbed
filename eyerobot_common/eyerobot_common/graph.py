"""The node graph's contract as plain data: namespace, topic and service names, QoS.

DESIGN.md's topic table, in one place that every package may import (this
package imports no ROS; each node turns a TopicSpec into an rclpy QoSProfile).
Names are relative to NAMESPACE unless they start with '/'.
"""

from dataclasses import dataclass

NAMESPACE = '/eyerobot'


@dataclass(frozen=True)
class TopicSpec:
    """A topic: its name and its QoS (always reliable; history depth; durability)."""

    name: str
    depth: int = 10
    transient_local: bool = False  # late joiners get the last `depth` messages


# Commands, the handshake and plans are reliable; the plan is transient local.
PATH_SAMPLE = TopicSpec('path_sample')
PLANNED_PATH = TopicSpec('planned_path', depth=1, transient_local=True)
MANUAL_DELTA = TopicSpec('manual_delta')
DELTA = TopicSpec('delta')
SERVO_JP = TopicSpec('actuators/servo_jp')
MEASURED_JS = TopicSpec('actuators/measured_js')
MEASURED_CP = TopicSpec('measured_cp')
SETPOINT_CP = TopicSpec('setpoint_cp')
REQUEST_NEXT_SAMPLE = TopicSpec('request_next_sample')
CONTROLLER_STATUS = TopicSpec('controller/status')
SIM_TIP_POSE = TopicSpec('sim/tip_pose')
SIM_STATUS = TopicSpec('sim/status')
CLOCK = TopicSpec('/clock')

# Services.
START_PATH = 'start_path'
ENTER_EYE = 'enter_eye'
HOLD, RESUME, STOP = 'hold', 'resume', 'stop'

# Frame ids (REP 103 names of DESIGN.md).
BASE_FRAME = 'base'
TIP_FRAME = 'tip'
