"""Kinematics of the eyerobot ophthalmic robot, in pure Python and numpy.

This package imports nothing of ROS and nothing else of eyerobot: every other
package may import it, and its functions take and return numpy arrays in SI
units (m, rad) in the frames named by DESIGN.md (`base`, `tip`, `eye`).
"""
