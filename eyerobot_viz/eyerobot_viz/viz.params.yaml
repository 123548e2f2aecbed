# The viz node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
viz:
  traced_path_step_m:
    type: double
    default_value: 5.0e-06
    description: add a point to the traced path when the tip has moved this far from the last
      one
    unit: m
    read_only: true
    validation:
      bounds<>: [0.0, 0.001]
  traced_path_every:
    type: int
    default_value: 5
    description: publish the traced path every this many joint states
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 100000]
  max_traced_points:
    type: int
    default_value: 50000
    description: the traced path keeps the newest this many points
    unit: '1'
    read_only: true
    validation:
      bounds<>: [2, 10000000]
  scene_file:
    shared: scene_file
  executor:
    shared: executor
  run_id:
    shared: run_id
