"""The live Foxglove bridge: the graph's topics, services and parameters over Foxglove's
WebSocket protocol (foxglove-sdk), so that Foxglove's panels watch and drive the robot.

    bridge_node   `eyerobot-foxglove`
"""
