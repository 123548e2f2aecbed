# The foxglove_bridge node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
foxglove_bridge:
  host:
    shared: host
    description: 'address the WebSocket server listens on (127.0.0.1: this machine only)'
  port:
    shared: port
    description: 'port of the WebSocket server (0: any free port, logged)'
    default_value: 8765
  discovery_period_s:
    type: double
    default_value: 0.5
    description: how often the graph is searched for new topics
    unit: s
    read_only: true
    validation:
      bounds<>: [0.01, 60.0]
  call_timeout_s:
    type: double
    default_value: 5.0
    description: longest wait for a ROS service or parameter answer
    unit: s
    read_only: true
    validation:
      gt<>: [0.1]
      lt_eq<>: [60.0]
  max_calls_per_s:
    type: int
    default_value: 20
    description: service calls a second one client may make; more are refused
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 10000]
  allow_control:
    type: bool
    default_value: false
    description: 'let clients command the graph (call services, set parameters, publish manual
      deltas), each once it has set control_token to the run''s token; false: read-only'
    read_only: true
  executor:
    shared: executor
  run_id:
    shared: run_id
