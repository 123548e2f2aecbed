"""PyBullet simulator of the eyerobot: URDF, eye and trocar scene, simulator node.

The simulator core imports no ROS; the sim node wraps it like robot hardware
(all six actuator set-points in one message, measured positions out).
"""
