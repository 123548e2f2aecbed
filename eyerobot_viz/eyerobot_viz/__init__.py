"""What 3D views (Foxglove, RViz) need to show the eyerobot in the eye.

    urdf_tree   a URDF's tree and its links' transforms (robot_state_publisher's work)
    markers     the eye, retina, trocar, RCM point and paths as visualization markers
    viz_node    `eyerobot-viz`: /robot_description, /tf, /tf_static, viz/scene,
                viz/traced_path
"""
