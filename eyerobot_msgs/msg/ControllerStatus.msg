# What the controller is doing and how well, published on controller/status at
# every state change and at a steady rate.

# Controller states (values of `state`).
uint8 IDLE = 0      # powered up, no task; holding the current set-point
uint8 ENTERING = 1  # running the trocar entry plan (align, translate, insert)
uint8 TRACKING = 2  # following path samples or manual deltas
uint8 HOLDING = 3   # holding the set-point: on request, after a refusal, or on stale state
uint8 DONE = 4      # the last path sample was reached
uint8 FAULT = 5     # cannot go on without an operator (see `text`)
uint8 RETRACTING = 6  # running the way out (pivot onto the trocar axis, withdraw, retract)

# stamp: time of this status; frame_id: frame of the errors below ("base").
std_msgs/Header header

# One of the state constants above.
uint8 state

# Control law in use: "rcm", "jacobian" or "delta_ik".
string mode

# Index of the path sample (or manual move) being tracked [1].
uint32 index

# True while a path is being traced: from `trace` until its last sample is reached, it is
# stopped or a fault ends it; also while it is held mid-path (resume goes on with it).
# The planner plans no other path meanwhile.
bool tracing_path

# Distance from the measured tip to the current target, in header.frame_id [m].
float64 tip_error

# Distance from the remote centre of motion (trocar inner point) to the needle
# line, in header.frame_id [m]; 0 while the needle is outside the eye.
float64 rcm_error

# The last delta the controller finished with (values of `event`), so that a sender
# (the jog CLI) can tell whether its move was reached or refused.
uint8 EVENT_NONE = 0     # none yet
uint8 EVENT_REACHED = 1  # the delta's target was reached (within reach_tolerance_m)
uint8 EVENT_REFUSED = 2  # the delta was refused; `text` says why
uint8 event
uint8 event_source   # TaskDelta.SOURCE_* of that delta
uint32 event_index   # TaskDelta.index of that delta [1]

# Human-readable detail: what happened last, or why a command was refused.
string text

# Why the controller is in FAULT, or HOLDING on its own for safety (values of
# `fault_code`; FAULT_NONE in every other state, and in a hold or a stop asked for). The
# controller core's Fault codes (eyerobot_control.codes, with a line of text each); `text`
# says the details.
uint8 FAULT_NONE = 0                  # no fault
uint8 FAULT_STATE_STALE = 1           # HOLDING: the measured state is older than state_timeout_s
uint8 FAULT_STATE_MOVED = 2           # the measured state came back away from where it was left
uint8 FAULT_SENSOR_JUMP = 3           # a reading changed faster than its actuator can move
uint8 FAULT_SENSOR_FROZEN = 4         # a reading stood still while its set-point moved
uint8 FAULT_ACTUATOR_STALL = 5        # HOLDING: an actuator trailed its set-point for stall_time_s
uint8 FAULT_ACTUATOR_SLIP = 6         # an actuator moved away from its set-point
uint8 FAULT_RCM_ERROR = 7             # the needle line beyond max_rcm_error_m off the RCM
uint8 FAULT_TIP_ERROR = 8             # the measured tip beyond max_tip_error_m off its set-point
uint8 FAULT_TROCAR_FORCE = 9          # the force on the trocar above max_trocar_force_n
uint8 FAULT_TIP_FORCE = 10            # the retina's force on the tip above max_tip_force_n
uint8 FAULT_RETINA_CONTACT = 11       # the needle touches the retina
uint8 FAULT_OUTSIDE_SAFE_REGION = 12  # HOLDING: the measured tip left the eye's safe region
uint8 FAULT_SAMPLE_REFUSED = 13       # HOLDING: a path sample was refused
uint8 FAULT_FOREIGN_RUN = 14          # another run on the domain: nothing is taken any more
uint8 fault_code

# Control periods the controller missed since it started (realtime: a gap of n periods
# between two states misses n - 1; always 0 in lockstep) [1].
uint32 missed_periods

# The longest gap between two control periods that missed any, since it started [s]; 0
# while none was missed.
float64 longest_gap
