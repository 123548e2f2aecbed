# The transforms between coordinate frames at one time: the message of /tf (moving
# frames, resent as they move) and /tf_static (fixed frames, latched).
geometry_msgs/TransformStamped[] transforms
