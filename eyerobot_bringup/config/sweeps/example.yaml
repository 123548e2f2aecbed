# An example sweep (docs/guides/sweeps.md): the rcm and jacobian laws on a small square
# (0.2 mm wide) on the ideal simulator, each run three times with its sensor noise, its
# noise seed and the square's rotation drawn: 6 runs of about a second each.
#   .venv/bin/eyerobot-sweep eyerobot_bringup/config/sweeps/example.yaml
name: example
fixed:
  shape: square
  fidelity: ideal
  params:
    planner.scale_m: 0.1e-3          # [m] a shape unit: the square 0.2 mm wide
    planner.step_m: 5e-5             # [m] between samples
    controller.measurement_filter_s: 0.02
    controller.reach_tolerance_m: 3e-6
grid:
  law: [rcm, jacobian]
monte_carlo:
  runs: 3
  seed: 2026                         # the sweep's own: the same draws every time
  draw:
    seed: {integers: [0, 999999]}    # the sensor noise's seed
    params:
      planner.rotation_rad: {uniform: [0.0, 1.5708]}
      sim.sensor_noise_std:          # [m, rad] each linear actuator's drawn on its own
        - {uniform: [0.0, 1e-6]}
        - {uniform: [0.0, 1e-6]}
        - {uniform: [0.0, 1e-6]}
        - {uniform: [0.0, 1e-6]}
        - {uniform: [0.0, 1e-6]}
        - 0.0                        # the roll's: none
