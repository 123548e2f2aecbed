"""The controller's status codes: its states, how a delta ended, where a delta came from,
and why it faulted or holds on its own (`Fault`, with a line of text each).

The core owns them (it imports no ROS) and sends them as they are: they are the values of
eyerobot_msgs' ControllerStatus and TaskDelta constants, and a test proves that each equals
its message's. Their names as the tools print them come from the messages, in
`eyerobot_common.status` (STATE_NAMES, FAULT_NAMES, ...), not from here.
"""

from enum import IntEnum


class State(IntEnum):
    """What the controller is doing: ControllerStatus.state."""

    IDLE = 0      # no task; holding the set-point
    ENTERING = 1  # running the trocar entry plan
    TRACKING = 2  # following path samples or manual deltas
    HOLDING = 3   # on request, after a refusal, or on stale state
    DONE = 4      # the last path sample was reached
    FAULT = 5     # cannot go on without an operator
    RETRACTING = 6  # running the way out of the eye (the entry in reverse)


class Event(IntEnum):
    """How the last delta ended: ControllerStatus.event (EVENT_*)."""

    NONE = 0
    REACHED = 1
    REFUSED = 2


class Source(IntEnum):
    """Where a delta came from: TaskDelta.source (SOURCE_*)."""

    PLANNER = 0
    MANUAL = 1


class Fault(IntEnum):
    """Why the controller is in FAULT, or HOLDING on its own for safety:
    ControllerStatus.fault_code (FAULT_*). NONE in every other state, and in a hold or a
    stop the operator asked for."""

    NONE = 0
    # The sensor watch: the measured state and each sensor's readings.
    STATE_STALE = 1       # HOLDING: the measured state is older than state_timeout_s
    STATE_MOVED = 2       # the state came back away from where it was left
    SENSOR_JUMP = 3       # a reading changed faster than its actuator moves
    SENSOR_FROZEN = 4     # a reading stood while its set-point moved
    # The actuator watch: the actuators against their set-points.
    ACTUATOR_STALL = 5    # HOLDING: an actuator trailed its set-point too long
    ACTUATOR_SLIP = 6     # an actuator moved away from its set-point
    # The limits watch: the needle in the eye.
    RCM_ERROR = 7         # the needle line beyond max_rcm_error_m off the RCM
    TIP_ERROR = 8         # the measured tip beyond max_tip_error_m off its set-point
    TROCAR_FORCE = 9      # the force on the trocar beyond max_trocar_force_n
    TIP_FORCE = 10        # the retina's force on the tip beyond max_tip_force_n
    RETINA_CONTACT = 11   # the needle touches the retina (by the kinematics)
    OUTSIDE_SAFE_REGION = 12  # HOLDING: the measured tip left the eye's safe region
    # The supervisor.
    SAMPLE_REFUSED = 13   # HOLDING: a path sample was refused (the status text says why)
    FOREIGN_RUN = 14      # another run on the domain: no state or command is taken


# What each code means, in one line (the status text says the details).
FAULT_TEXTS = {
    Fault.NONE: 'no fault',
    Fault.STATE_STALE: 'the measured state is late (older than state_timeout_s): holding',
    Fault.STATE_MOVED: 'the measured state came back away from where it was left: the '
                       'robot moved meanwhile',
    Fault.SENSOR_JUMP: "a sensor's reading jumped, faster than its actuator can move",
    Fault.SENSOR_FROZEN: 'a sensor read the same while its set-point moved: frozen (or its '
                         'actuator blocked)',
    Fault.ACTUATOR_STALL: 'an actuator trailed its set-point by more than stall_tolerance_m '
                          'for stall_time_s: holding where it is',
    Fault.ACTUATOR_SLIP: 'an actuator moved away from its set-point: it slipped',
    Fault.RCM_ERROR: 'the needle line is off the RCM by more than max_rcm_error_m',
    Fault.TIP_ERROR: 'the measured tip is off its set-point by more than max_tip_error_m',
    Fault.TROCAR_FORCE: 'the needle pushes the trocar with more than max_trocar_force_n',
    Fault.TIP_FORCE: "the retina's force on the tip is above max_tip_force_n: the needle "
                     'touches the retina',
    Fault.RETINA_CONTACT: 'the needle touches the retina',
    Fault.OUTSIDE_SAFE_REGION: "the measured tip left the eye's safe region: holding",
    Fault.SAMPLE_REFUSED: 'a path sample was refused: holding',
    Fault.FOREIGN_RUN: 'another run is on the domain: its messages cannot be told from '
                       "this run's",
}
