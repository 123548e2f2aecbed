# The panel node's parameters (eyerobot_common.schema: generate_parameter_library's
# format, with `unit`). The node declares these; the reference docs list them.
panel:
  host:
    shared: host
    description: 'address the web server listens on (127.0.0.1: this machine only)'
  port:
    shared: port
    description: 'port of the web server (0: any free port, logged)'
    default_value: 8080
  update_rate_hz:
    type: double
    default_value: 25.0
    description: state messages to each page a second
    unit: Hz
    read_only: true
    validation:
      bounds<>: [1.0, 100.0]
  call_timeout_s:
    type: double
    default_value: 10.0
    description: longest wait for an answer of the graph
    unit: s
    read_only: true
    validation:
      gt<>: [0.1]
      lt_eq<>: [120.0]
  max_pages:
    type: int
    default_value: 16
    description: pages connected at once; more are refused
    unit: '1'
    read_only: true
    validation:
      bounds<>: [1, 1000]
  allowed_origins:
    type: string
    default_value: ''
    description: web origins besides the panel's own that may open it, space-separated scheme://host:port
      (a proxy in front of it); default none
    read_only: true
  scene_file:
    shared: scene_file
  executor:
    shared: executor
  run_id:
    shared: run_id
