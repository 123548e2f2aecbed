"""Path planning for the eyerobot: shapes, placement in the eye, the entry plan.

The planning core is plain Python and numpy; the planner node only converts
messages, holds parameters and calls the core.
"""
