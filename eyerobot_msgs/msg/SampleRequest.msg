# The controller asks the planner for one path sample (request_next_sample).
# The request is idempotent: asking for index k twice gets sample k twice.

# stamp: when the request was sent; frame_id is unused (empty).
std_msgs/Header header

# Index of the sample wanted, 0-based [1].
uint32 index
