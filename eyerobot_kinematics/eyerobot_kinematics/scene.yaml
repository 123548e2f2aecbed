# The eyerobot scene: the eye, the trocar, and the plane the shapes are traced in.
# Every node reads this one file. Frame: base (DH frame 0, also the simulator's
# world frame). SI units: m, rad.
#
# How the defaults were chosen: the trocar axis is the needle line of the pose
# q = (0, 4 deg, 0, -3 deg, 22 mm, 0), moved by (0, +1.0, -1.5) mm so that the
# entry must translate as well as turn; it is tilted 5.0 deg from the home needle
# axis (-x), and its outer end is 2.4 mm in front of the home tip (along -x).
# The shape plane is 11 mm past the RCM, 0.5 mm before the eye centre. Tests
# prove the default shapes are reachable with the needle through the RCM.
frame: base

eye:
  centre: [-0.0718456, 0.0875189, 0.0581033]  # [m]
  radius: 0.012                  # outer radius of the eyeball [m]
  wall_thickness: 0.0005         # sclera and retina [m]; inner surface at radius - wall
  # The retina lines the inner wall within this angle of the posterior pole
  # (the point of the eye opposite the trocar) [rad]; 2.0944 rad = 120 deg.
  retina_half_angle: 2.0944
  # Tip targets must stay at least this far inside the inner wall [m].
  safety_margin: 0.001

trocar:
  outer: [-0.0564046, 0.0867076, 0.0570236]  # outer end, outside the eye [m]
  inner: [-0.0603894, 0.0869170, 0.0573022]  # inner end: the remote centre of motion [m]
  bore_radius: 0.0003            # inner radius of the cannula [m] (needle radius 0.2 mm)
  outer_radius: 0.00045          # outer radius of the cannula [m]

shape_plane:
  depth: 0.011                   # distance from the RCM along the trocar axis [m]
  scale: 0.0015                  # default size of one shape unit [m]: unit shapes 3 mm wide
