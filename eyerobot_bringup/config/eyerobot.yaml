# The parameters of eyerobot's nodes, in ROS 2's --params-file format: a section per
# node (its full name) and `/**` for every node. eyerobot-launch and eyerobot-demo
# start the graph with this file (or `--params-file FILE`), after checking every
# section, name and value against the nodes' parameter tables; `--set NODE.NAME=VALUE`
# changes one value. Units: SI (m, s, rad). Each node's other parameters keep the
# defaults of its table (`eyerobot-<node> --help` and `ros2 param describe` show them; the
# guides docs/guides/simulator.md, planner.md, control.md).
/**:
  ros__parameters:
    executor: events              # rclpy's EventsExecutor; single_threaded: the fallback
    # The loop-wide settings go here, once for every node (a node's own value is refused):
    # timing (lockstep | realtime) and control_period_s [s]; their defaults, lockstep and
    # 0.002, are eyerobot_common/shared.params.yaml's.
/eyerobot/sim:
  ros__parameters:
    fidelity: realistic           # ideal | dynamic | realistic
    clock_every: 10               # /clock every 10 periods (20 ms of sim time): the planner
                                  # and the views only stamp with it; the loop runs on
                                  # measured_js's stamps
    ground_truth_every: 5         # sim/tip_pose, trocar_force, tip_deflection at 100 Hz of
                                  # sim time: what the bag's figures are computed from
/eyerobot/planner:
  ros__parameters:
    shape: heart                  # square | circle | heart | point | a shape file
    use_sim_time: true            # stamps in sim time (/clock), as in lockstep
/eyerobot/delta:
  ros__parameters:
    source: planner               # planner: trace the path; manual: pass manual_delta
/eyerobot/controller:
  ros__parameters:
    law: rcm                      # the control law: rcm | jacobian | delta_ik | a plug-in's
/eyerobot/viz:
  ros__parameters:
    use_sim_time: true
/eyerobot/recorder:
  ros__parameters:
    flush_period_s: 0.5           # [s]
/eyerobot/foxglove_bridge:
  ros__parameters:
    port: 8765
/eyerobot/panel:
  ros__parameters:
    port: 8080                    # http://127.0.0.1:8080/
