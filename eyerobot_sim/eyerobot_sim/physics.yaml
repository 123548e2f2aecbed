# The simulator's physical model: the piezo actuators, the needle's bending, the
# trocar's spring, the sensors. The equations are in docs/physics.md.
#
# Every number has its unit and its source. "assumed" means no measurement of this
# robot exists: the value is a typical one from the literature or a data sheet, and
# is here to be replaced by a measurement. SI units throughout.

piezo:  # stick-slip positioners L1..L5 (R6, the needle roll, is an ideal servo)
  step:
    value: 1.0e-6
    unit: m
    source: "assumed: coarse step of stick-slip positioners, 0.5-1.5 um in their data sheets (e.g. SmarAct SLC and attocube ECS series)"
  step_spread:
    value: 0.05
    unit: "1"
    source: "assumed: +-5 % spread of the step size (uniform), as such positioners show"
  asymmetry:
    value: 0.05
    unit: "1"
    source: "assumed: backward steps about 5 % shorter than forward ones"
  max_step_rate:
    value: 18000.0
    unit: Hz
    source: "assumed: the highest step rate of such drives, about 18 kHz"
  fine_range:
    value: 2.0e-6
    unit: m
    source: "assumed: within this of a standing target the drive switches to its fine (scan) mode; twice the coarse step, so that the coarse steps always hand over"
  fine_resolution:
    value: 1.0e-9
    unit: m
    source: "robot.yaml's actuator resolution (DESIGN.md: 1 nm, assumed)"
  blocking_force:
    value: 2.5
    unit: N
    source: "assumed: blocking force of such positioners, 1.5-3.5 N; a step shrinks by (1 - F_load / F_block) against an axial load"
  holding_force:
    value: 2.0
    unit: N
    source: "assumed: beyond this axial load the slider slips (below the blocking force, as stick-slip drives show)"
  slip_speed:
    value: 1.0e-3
    unit: m/s
    source: "assumed: speed of a slipping slider"
  load_filter:
    value: 0.005
    unit: s
    source: "chosen: the drives feel the axial load averaged with this time constant; the 1 kHz simulation moves a slider in jumps of a period's steps, whose inertial spikes (up to 3 N with 2 ms control periods) no drive stepping at kHz rates feels"

links:  # the robot's parts (eyerobot_sim.urdf): masses and inertias from their volumes
  density:
    value: 2700.0
    unit: kg/m^3
    source: "assumed: aluminium (2700 kg/m^3) for every part; the real robot's materials were not found"

motors:  # the joints' motors in PyBullet (fidelity dynamic and realistic)
  position_gain:
    value: 0.2
    unit: "1"
    source: "chosen: PyBullet's POSITION_CONTROL gain kp, a first-order lag of dt / kp (5 ms at 1 kHz): over-damped, no overshoot (tested)"
  roll_torque:
    value: 0.01
    unit: N m
    source: "assumed: torque limit of the needle roll R6"

sensor:  # the actuators' position sensors (fidelity realistic), on top of the node's sensor model
  noise_std:
    value: 3.0e-9
    unit: m
    source: "assumed: a few nm of noise, as the issue's stick-slip positioners' sensors show"
  quantisation:
    value: 1.0e-9
    unit: m
    source: "assumed: the sensors read to 1 nm"
  latency:
    value: 0.002
    unit: s
    source: "assumed: 1-2 control periods (1-2 ms) from reading to the controller"

needle:  # a 27 G cannula, clamped at its hub, free to bend along its shaft (robot.yaml: length)
  outer_diameter:
    value: 0.41e-3
    unit: m
    source: "ISO 9626:2016, 27 G regular wall: 0.406-0.419 mm"
  inner_diameter:
    value: 0.21e-3
    unit: m
    source: "ISO 9626:2016, 27 G regular wall: at least 0.184 mm; 0.21 mm typical"
  youngs_modulus:
    value: 200.0e+9
    unit: Pa
    source: "AISI 304 stainless steel, 193-200 GPa (data sheets)"

trocar:  # the cannula in the sclera, as a lateral spring at its inner end (the RCM)
  lateral_stiffness:
    value: 100.0
    unit: N/m
    source: "assumed: stiffness of the sclera holding a trocar, order of 100 N/m"

retina:  # the inner wall's tissue where the needle's tip presses on it
  stiffness:
    value: 8.0
    unit: N/m
    source: "assumed: a flat punch of the needle's radius a = 0.2 mm on an elastic half-space, k = 2 E a (Boussinesq), with the retina's Young's modulus E of order 20 kPa"
