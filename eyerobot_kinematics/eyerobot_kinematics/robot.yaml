# The eyerobot robot model: the seed's DH table (from Gschirr 2014), the PCJM
# spacing and the actuator limits. SI units throughout: m, rad, s.
#
# DH table, standard convention: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# `theta` and `d` are the constant parts; a revolute joint adds q_i to theta,
# a prismatic joint adds q_i to d. At q = 0 the tip is at (-54.02, 82.50,
# 54.50) mm in `base` and the needle points along -x (tested).
dh:
  #  joint  type        theta [rad]           d [m]    a [m]    alpha [rad]
  - [q0,    prismatic,   0.0,                 0.022,   0.0,     -1.5707963267948966]  # d1 + q0
  - [q1,    revolute,   -1.5707963267948966,  0.020,   0.0325,   0.0]                 # q1 - pi/2, d2, l1
  - [q2,    prismatic,   1.5707963267948966,  0.022,   0.00133,  1.5707963267948966]  # d3 + q2, l2
  - [q3,    revolute,    1.5707963267948966,  0.0,     0.0405,  -1.5707963267948966]  # q3 + pi/2, l3
  - [q4,    prismatic,   0.0,                 0.05535, 0.0,      0.0]                 # d4 + q4
  - [q5,    revolute,    0.0,                 0.0,     0.0,      0.0]                 # needle roll

# Distance between the two parallel actuators of each PCJM [m]:
# q1 = atan((L2 - L1) / d), q3 = atan((L3 - L4) / d).
pcjm_spacing: 0.017

# Actuators, in the order of the actuator vector a = (L1, L2, L3, L4, L5, R6).
# ASSUMPTIONS: the published stroke, speed and resolution of the piezo
# actuators were not found; these are the defaults of DESIGN.md.
actuators:
  #  name  lower [m|rad]         upper [m|rad]        max speed [m/s|rad/s]  resolution [m|rad]
  - [L1,   -0.025,               0.025,               0.005,                 1.0e-9]
  - [L2,   -0.025,               0.025,               0.005,                 1.0e-9]
  - [L3,   -0.025,               0.025,               0.005,                 1.0e-9]
  - [L4,   -0.025,               0.025,               0.005,                 1.0e-9]
  - [L5,    0.0,                 0.050,               0.005,                 1.0e-9]
  - [R6,   -3.141592653589793,   3.141592653589793,   3.141592653589793,     1.0e-9]

# The needle: a straight shaft ending at the tip (DH frame 6), along the tip z axis.
needle:
  diameter: 0.0004   # [m] (27 G; the seed's range is 0.3 - 0.6 mm)
  length: 0.030      # shaft from the hub to the tip [m]

# Named joint configurations q = (q0 .. q5) [m, rad, m, rad, m, rad].
named_poses:
  home: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
