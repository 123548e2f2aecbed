# What several nodes have, written once: a node's schema names it with `shared: NAME`
# (eyerobot_common.schema), and may give its own description or default.
shared:
  executor:
    type: string
    default_value: events
    description: 'the executor that spins the node: ''events'' (rclpy''s EventsExecutor) or ''single_threaded''
      (rclpy''s default, the fallback)'
    read_only: true
    validation:
      eyerobot::one_of_from<>: ['eyerobot_common.parameters:EXECUTORS']
  scene_file:
    type: string
    default_value: ''
    description: scene YAML file; empty = the default scene of eyerobot_kinematics
    read_only: true
  run_id:
    type: string
    default_value: ''
    description: 'this run''s identity (eyerobot-launch gives one to all of a run''s nodes): a
      node that hears another run on its ROS_DOMAIN_ID refuses to go on and says so; '''' = none
      (no check)'
    read_only: true
  drop_share:
    type: double
    default_value: 0.0
    description: 'fault injection: share of messages not sent'
    unit: '1'
    read_only: true
    validation:
      bounds<>: [0.0, 0.99]
  drop_seed:
    type: int
    default_value: 0
    description: seed of the drop_share random choice
    unit: '1'
    read_only: true
    validation:
      bounds<>: [0, 2147483648]
  link_delay_s:
    type: double
    default_value: 0.0
    description: 'fault injection: every message on its topics leaves this much later, in order
      (a network link''s delay); 0 = at once'
    unit: s
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
  host:
    type: string
    default_value: 127.0.0.1
    description: 'address the server listens on (127.0.0.1: this machine only)'
    read_only: true
  port:
    type: int
    default_value: 0
    description: 'port of the server (0: any free port, logged)'
    unit: '1'
    read_only: true
    validation:
      bounds<>: [0, 65535]
  # The loop-wide settings: set once for every node (the params file's `/**` section,
  # `eyerobot-launch --set control_period_s=...`), so that the nodes of a loop cannot
  # disagree on them; a node's own value is refused (eyerobot_common.schema.LOOP_WIDE).
  control_period_s:
    type: double
    default_value: 0.002
    description: 'time per control period: the simulator advances this much per set-point in
      lockstep, and publishes its state this often in realtime'
    unit: s
    read_only: true
    validation:
      bounds<>: [1.0e-05, 1.0]
  timing:
    type: string
    default_value: lockstep
    description: '''lockstep'': one control period per set-point (the simulator waits for
      each servo_jp and publishes /clock); ''realtime'': the simulator steps on the wall
      clock and a controller period lasts as long as the measured state''s time advanced
      since the last (at most one period; only the newest state is taken)'
    read_only: true
    validation:
      eyerobot::one_of_from<>: ['eyerobot_common.schema:TIMINGS']
