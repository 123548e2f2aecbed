"""The web panel of the eyerobot graph (`eyerobot-panel`): the seed's GUI in a browser.

    protocol    what the page and the server say to each other (no ROS): the commands
                the page may send, checked; the views' geometry
    panel_node  the node: an aiohttp server on localhost, the graph through rclpy
"""
