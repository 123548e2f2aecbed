"""The bag format: rosbag2 (Jazzy) with its MCAP storage, as writer.py writes it.

A bag is a directory `<name>/` holding `<name>_0.mcap` and `metadata.yaml`
(rosbag2 bag format version 9). In the MCAP file: profile `ros2`; one schema per
message type, encoding `ros2msg`, whose data is what rosbag2 writes
(eyerobot_common.definitions.message_definition); message encoding `cdr`; per
channel the metadata `offered_qos_profiles` (YAML) and `topic_type_hash`
(RIHS01_...). Messages are the CDR bytes as they arrived; log time = receive time. Chunks are zstd
compressed, and `flush()` finishes the open chunk so that a killed writer loses
only what came after the last flush. The same QoS text goes to the channel and to
metadata.yaml (rosbags matches them and reads nothing from a mismatch).
"""

BAG_VERSION = 9
ROS_DISTRO = 'jazzy'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
RECORDER_METADATA = 'eyerobot_recorder'  # MCAP metadata record: counts and drops


class BagError(ValueError):
    """A bag that cannot be written or read, with the reason."""
