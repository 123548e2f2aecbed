"""Control of the eyerobot: delta and controller nodes, jog CLI, recorder, bag tools.

The control laws are plain Python and numpy; the nodes only convert messages,
hold parameters and call the core.
"""
