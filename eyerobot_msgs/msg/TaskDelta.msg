# A change of the needle-tip target, in task space. The delta node turns planner
# samples into deltas (sample k minus sample k-1); the jog CLI sends manual ones.

# Where the delta comes from (values of `source`).
uint8 SOURCE_PLANNER = 0  # from path samples, through the delta node
uint8 SOURCE_MANUAL = 1   # a manual incremental move (eyerobot-jog)

# stamp: when the delta was made.
# frame_id: frame of `delta`; always "base".
std_msgs/Header header

# For SOURCE_PLANNER: index of the path sample this delta leads to [1].
# For SOURCE_MANUAL: the sender's sequence number of this move [1].
uint32 index

# Change of the tip target, in header.frame_id [m].
geometry_msgs/Vector3 delta

# One of the SOURCE_* constants above.
uint8 source

# For SOURCE_PLANNER: true if this delta leads to the path's last sample.
bool last
