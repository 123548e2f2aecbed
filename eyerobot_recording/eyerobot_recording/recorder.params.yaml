# The recorder node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
recorder:
  output:
    type: string
    default_value: ''
    description: bag directory to write; empty = runs/<date-time>
    read_only: true
  topics:
    type: string_array
    default_value: ['']
    description: topics to record; [''] = every /eyerobot topic and the graph's global ones (/clock,
      /joint_states, /robot_description, /tf, /tf_static)
    read_only: true
  discovery_period_s:
    type: double
    default_value: 0.5
    description: how often the graph is searched for new topics
    unit: s
    read_only: true
    validation:
      bounds<>: [0.01, 60.0]
  flush_period_s:
    type: double
    default_value: 0.5
    description: how often the bag is flushed
    unit: s
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [1.0]
  take_period_s:
    type: double
    default_value: 0.002
    description: how often the messages waiting are taken (each topic keeps up to its subscription
      depth waiting)
    unit: s
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [0.5]
  executor:
    shared: executor
  run_id:
    shared: run_id
