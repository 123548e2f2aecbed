# The planner node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
planner:
  shape:
    type: string
    default_value: heart
    description: built-in shape (square, circle, heart, point) or a shape file
    read_only: false
  scale_m:
    type: double
    default_value: 0.0
    description: size of one shape unit; 0 = the scene default
    unit: m
    read_only: false
    validation:
      bounds<>: [0.0, 0.012]
  centre:
    type: double_array
    default_value: [0.0]
    description: shape centre in base, 3 values; [0.0] = the scene default
    unit: m
    read_only: false
    validation:
      element_bounds<>: [-1.0, 1.0]
      eyerobot::size_one_of<>: [[1, 3]]
  rotation_rad:
    type: double
    default_value: 0.0
    description: rotation of the shape about the trocar axis
    unit: rad
    read_only: false
    validation:
      bounds<>: [-6.283185307179586, 6.283185307179586]
  step_m:
    type: double
    default_value: 5.0e-05
    description: largest distance between two samples
    unit: m
    read_only: false
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.001]
  loops:
    type: int
    default_value: 1
    description: times the shape is traced
    unit: '1'
    read_only: false
    validation:
      bounds<>: [1, 1000]
  densify:
    type: string
    default_value: resample
    description: '''resample'' (spacing <= step_m), ''midpoint'' (the seed''s) or ''none'''
    read_only: false
    validation:
      eyerobot::one_of_from<>: ['eyerobot_planner.placement:DENSIFY_MODES']
  scene_file:
    shared: scene_file
  drop_share:
    shared: drop_share
    description: 'fault injection: share of samples not sent'
  drop_seed:
    shared: drop_seed
  executor:
    shared: executor
  run_id:
    shared: run_id
