# The sim node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
sim:
  fidelity:
    type: string
    default_value: realistic
    description: 'physics: ''ideal'' (kinematic, exact), ''dynamic'' (PyBullet motors, gravity),
      ''realistic'' (dynamic, stick-slip piezos, the needle bending in the spring trocar, the
      sensors'' noise and latency); docs/physics.md'
    read_only: true
    validation:
      eyerobot::one_of_from<>: ['eyerobot_sim.simulator:FIDELITIES']
  timing:
    shared: timing
  physics_rate_hz:
    type: double
    default_value: 1000.0
    description: physics steps per simulated second
    unit: Hz
    read_only: true
    validation:
      bounds<>: [1.0, 100000.0]
  control_period_s:
    shared: control_period_s
  sensor_noise_std:
    type: double_array
    default_value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    description: sensor noise sigma per actuator L1..L5, R6
    unit: m for L1..L5, rad for R6
    read_only: false
    validation:
      element_bounds<>: [0.0, 0.001]
      fixed_size<>: [6]
  sensor_bias:
    type: double_array
    default_value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    description: sensor bias per actuator L1..L5, R6
    unit: m for L1..L5, rad for R6
    read_only: false
    validation:
      element_bounds<>: [-0.001, 0.001]
      fixed_size<>: [6]
  sensor_quantisation:
    type: double_array
    default_value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    description: sensor reading step per actuator L1..L5, R6; 0 = none
    unit: m for L1..L5, rad for R6
    read_only: false
    validation:
      element_bounds<>: [0.0, 0.001]
      fixed_size<>: [6]
  sensor_seed:
    type: int
    default_value: 0
    description: seed of the sensor noise
    unit: '1'
    read_only: true
    validation:
      bounds<>: [0, 2147483648]
  initial_actuators:
    type: double_array
    default_value: [0.0]
    description: actuator positions at start, e.g. where a restarted simulator left the robot;
      [0.0] = the home pose
    unit: m for L1..L5, rad for R6
    read_only: true
    validation:
      element_bounds<>: [-3.141592653589793, 3.141592653589793]
      eyerobot::size_one_of<>: [[1, 6]]
  scene_file:
    shared: scene_file
  gui:
    type: bool
    default_value: false
    description: open the PyBullet window, a view of the simulation aimed at the eye (needs a
      display)
    read_only: true
  joint_states_every:
    type: int
    default_value: 20
    description: publish /joint_states (for 3D views) every this many control periods (the last
      one again with each keep-alive)
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 1000000]
  ground_truth_every:
    type: int
    default_value: 1
    description: publish the ground truth (sim/tip_pose, sim/trocar_force, sim/tip_deflection)
      every this many control periods; every keep-alive too
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 1000000]
  clock_every:
    type: int
    default_value: 1
    description: 'lockstep: publish /clock every this many control periods (the time of nodes
      with use_sim_time then moves in steps of as many periods); every keep-alive too'
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 1000000]
  faults:
    type: string
    default_value: ''
    description: faults of the real robot injected at a sim time (fidelity realistic), ';' between
      them, e.g. 'stall L2 at 1.5; sensor_jump L4 at 3 by 2e-4' (eyerobot_sim.faults); '' = none
    read_only: true
  link_delay_s:
    shared: link_delay_s
    description: 'fault injection: every message on every topic the simulator publishes leaves
      this much later, in order (a network link''s delay); 0 = at once'
  executor:
    shared: executor
  run_id:
    shared: run_id
