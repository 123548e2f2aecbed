"""Recording runs into rosbag2-compatible MCAP bags, and reading them back.

    recorder    the recorder node (`eyerobot-record`)
    bag_format  what a bag looks like: rosbag2 (Jazzy) with MCAP storage, schemas
    writer      BagWriter
    reader      open_bag(), read_messages(): reading, with recovery of damaged files
    contents    info(), export_csv()
    analysis    report(): how well a run went
    plot        plot(): the run as a PNG
    play        playing a bag back: the schedule, the topics and their QoS (no ROS)
    player      the player node and its shell (`eyerobot-bag play`)
    cli         `eyerobot-bag` (info, export, plot, report)

The front door: open_bag, read_messages, Bag, BagWriter, BagError.
"""

from .bag_format import BagError
from .reader import Bag, open_bag, read_messages
from .writer import BagWriter

__all__ = ['Bag', 'BagError', 'BagWriter', 'open_bag', 'read_messages']
