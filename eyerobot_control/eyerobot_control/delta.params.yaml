# The delta node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
delta:
  source:
    type: string
    default_value: planner
    description: '''planner'': deltas from path samples; ''manual'': pass manual_delta'
    read_only: false
    validation:
      eyerobot::one_of_from<>: ['eyerobot_common.graph:DELTA_SOURCES']
  offset:
    type: double_array
    default_value: [0.0, 0.0, 0.0]
    description: constant offset added to every path sample, in base
    unit: m
    read_only: false
    validation:
      element_bounds<>: [-0.01, 0.01]
      fixed_size<>: [3]
  drop_share:
    shared: drop_share
    description: 'fault injection: share of deltas not sent'
  drop_seed:
    shared: drop_seed
    default_value: 1
  scene_file:
    shared: scene_file
  executor:
    shared: executor
  run_id:
    shared: run_id
