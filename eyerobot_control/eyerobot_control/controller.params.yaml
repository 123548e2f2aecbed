# The controller node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; its core's ControllerConfig is built from
# those it names (eyerobot_control.config); the reference docs list them.
controller:
  law:
    type: string
    default_value: rcm
    description: 'the control law, a plug-in known by its name: ''rcm'', ''jacobian'', ''delta_ik''
      or another package''s (a law of your own: docs/guides/control.md#a-law-of-your-own); a new
      one is taken at the next rest (IDLE, HOLDING, DONE or FAULT)'
    read_only: false
    validation:
      eyerobot::one_of_from<>: ['eyerobot_control.laws:law_names']
  control_period_s:
    shared: control_period_s
  max_tip_speed_mps:
    type: double
    default_value: 0.001
    description: tip set-point speed limit
    unit: m/s
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.01]
  reach_tolerance_m:
    type: double
    default_value: 1.0e-06
    description: a sample is reached when the tip is this close
    unit: m
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.001]
  # The first delta goes from the entry point to sample 0.
  max_delta_m:
    type: double
    default_value: 0.01
    description: largest delta taken
    unit: m
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.05]
  # A manual move's own limit: a jog inside a 24 mm eye is a small step.
  max_manual_delta_m:
    type: double
    default_value: 0.001
    description: largest manual move (a jog) taken
    unit: m
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.05]
  jacobian_gain_per_s:
    type: double
    default_value: 200.0
    description: gain of the jacobian law
    unit: 1/s
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [10000.0]
  # So that the realistic robot's actuators keep up with the set-points (docs/physics.md).
  actuator_speed_share:
    type: double
    default_value: 0.6
    description: 'set-points move each actuator at most at this share of its max speed (the piezos
      track exactly up to 0.6: docs/physics.md)'
    unit: '1'
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [1.0]
  request_timeout_s:
    type: double
    default_value: 0.2
    description: ask for a sample again after this long
    unit: s
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [60.0]
  state_timeout_s:
    type: double
    default_value: 0.5
    description: hold when the measured state is older than this (wall clock)
    unit: s
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [60.0]
  # In lockstep nothing moves while the state is late.
  resume_on_fresh_state:
    type: bool
    default_value: false
    description: 'after a hold on stale state: go on by itself when the state comes back where
      it was left (true) or hold until resume (false)'
    read_only: false
  # Assumed: the realistic piezos trail by <= 7 um (speed share 0.6 of 5 mm/s times 2 ms
  # latency, plus a 1 um step).
  stall_tolerance_m:
    type: double
    default_value: 5.0e-05
    description: 'an actuator this far from its set-point (rad for R6) for stall_time_s is a stall:
      hold'
    unit: m
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.01]
  stall_time_s:
    type: double
    default_value: 0.05
    description: how long an actuator may trail its set-point by more than stall_tolerance_m (sim
      time)
    unit: s
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [10.0]
  # Assumed (and max_tip_error_m): 50 um, ten times what the realistic robot trails its
  # set-point by while tracing (4-6 um, with 0.08 um off the RCM:
  # eyerobot_bringup/test/test_fault_detection.py).
  max_rcm_error_m:
    type: double
    default_value: 5.0e-05
    description: 'law rcm, inside the eye: the measured needle line this far off the RCM is a
      fault (stop); 0 = off'
    unit: m
    read_only: false
    validation:
      bounds<>: [0.0, 0.01]
  max_tip_error_m:
    type: double
    default_value: 5.0e-05
    description: 'inside the eye: the measured tip this far from its set-point is a fault (stop);
      0 = off'
    unit: m
    read_only: false
    validation:
      bounds<>: [0.0, 0.01]
  # The run's default limit (the demo's --max-trocar-force-mn).
  max_trocar_force_n:
    type: double
    default_value: 0.0075
    description: the needle's force on the trocar (sim/trocar_force) beyond this is a fault (stop);
      0 = off
    unit: N
    read_only: false
    validation:
      bounds<>: [0.0, 10.0]
  # Assumed: 0.25 mN, of the order of force-sensing micro-tools' resolution (31 um of
  # indentation at the simulator's 8 N/m retina).
  max_tip_force_n:
    type: double
    default_value: 0.00025
    description: 'the retina''s force on the tip (sim/tip_force) beyond this is the needle touching
      the retina: a fault (stop); 0 = off'
    unit: N
    read_only: false
    validation:
      bounds<>: [0.0, 10.0]
  # Assumed: 10 periods; the realistic sensors' noise (3 nm) makes two equal readings of one
  # actuator a matter of chance, ten in a row never.
  freeze_periods:
    type: int
    default_value: 10
    description: a sensor reading exactly the same for this many states while its set-point moved
      freeze_motion_m is frozen (a fault); 0 = off
    unit: '1'
    read_only: false
    validation:
      bounds<>: [0, 100000]
  freeze_motion_m:
    type: double
    default_value: 2.0e-06
    description: how far the set-point must move for an unchanged reading to be a frozen sensor
    unit: m for L1..L5, rad for R6
    read_only: false
    validation:
      bounds<>: [0.0, 0.01]
  # Assumed: 10 um, a thousand times the realistic sensors' noise.
  sensor_jump_m:
    type: double
    default_value: 1.0e-05
    description: a reading that changes by more than its actuator can move plus this is a sensor
      jump (a fault); 0 = off
    unit: m for L1..L5, rad for R6
    read_only: false
    validation:
      bounds<>: [0.0, 0.01]
  measurement_offset:
    type: double_array
    default_value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    description: added to the measured actuators (calibration); a new one is taken at the next
      rest
    unit: m for L1..L5, rad for R6
    read_only: false
    validation:
      element_bounds<>: [-0.01, 0.01]
      fixed_size<>: [6]
  # Against sensor noise: it feeds only the reach check and the status, never the
  # set-points (they integrate from the last set-point).
  measurement_filter_s:
    type: double
    default_value: 0.0
    description: low-pass time constant on the measured actuators; 0 = none
    unit: s
    read_only: false
    validation:
      bounds<>: [0.0, 10.0]
  timing:
    shared: timing
  pose_publish_every:
    type: int
    default_value: 10
    description: publish measured_cp and setpoint_cp every this many periods (at the first period
      of each block of them by the state's stamp)
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 10000]
  drop_share:
    shared: drop_share
    description: 'fault injection: share of sample requests not sent'
  drop_seed:
    shared: drop_seed
    default_value: 2
  link_delay_s:
    shared: link_delay_s
    description: 'fault injection: every message on /eyerobot/actuators/servo_jp leaves this much
      later, in order (a network link''s delay); 0 = at once'
  trace_after_entry:
    type: bool
    default_value: true
    description: trace the planner path as soon as the entry is done
    read_only: false
  entry_clearance_m:
    type: double
    default_value: 0.001
    description: tip distance before the trocar while aligning
    unit: m
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.02]
  entry_depth_m:
    type: double
    default_value: 0.0
    description: insertion past the RCM; 0 = to the shape plane's centre (the scene's shape depth)
    unit: m
    read_only: false
    validation:
      bounds<>: [0.0, 0.024]
  insertion_speed_mps:
    type: double
    default_value: 0.002
    description: needle insertion speed
    unit: m/s
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.005]
  progress_file:
    type: string
    default_value: ''
    description: file that keeps the next sample to trace, so that a restarted controller goes
      on from there; empty = none
    read_only: true
  scene_file:
    shared: scene_file
  executor:
    shared: executor
  run_id:
    shared: run_id
