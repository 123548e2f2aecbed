# One sample of a planned needle-tip path, sent by the planner in answer to a
# SampleRequest (the request_next_sample handshake). Asking again for the same
# index returns the same sample.

# stamp: the stamp of the SampleRequest this sample answers.
# frame_id: frame of `position`; always "base" (DH frame 0, the robot base).
std_msgs/Header header

# Index of this sample in the path, 0-based [1].
uint32 index

# Number of samples in the path; valid indexes are 0 .. count - 1 [1].
uint32 count

# Tip target of this sample, in header.frame_id [m].
geometry_msgs/Point position

# True on the final sample of the path (index == count - 1).
bool last

# Name of the shape the path traces (square, circle, heart, point, or the file
# name of a custom shape).
string shape
