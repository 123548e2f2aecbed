"""The ROS glue every eyerobot node and tool shares, written once.

    graph       the node graph's table: every topic and service, its type and QoS; qos()
    nodes       run_node(): the one main of every node (init, spin, clean shutdown)
    parameters  Param and declare_parameters(): the one way to declare parameters
    messages    pose_stamped(), stamps, message_class()
    status      the names of the message constants, read from the message classes
    faults      Dropper, LinkDelay: fault injection (lost messages, a link's delay)
    domains     claim_domain_id(): a ROS_DOMAIN_ID of one's own (tests, the demo)

It imports the pure cores' kinematics and ROS; no node package.
"""
