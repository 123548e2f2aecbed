"""Recording runs into rosbag2-compatible MCAP bags, and reading them back.

The recorder node (`recorder`), the bag format, writing and reading with recovery
(`bag_format`, `writer`, `reader`), the run's figures and plots (`analysis`, `plot`), and
`eyerobot-bag` (`cli`); docs/architecture.md lists every module. The front door:
open_bag, read_messages, Bag, BagWriter, BagError.
"""

from .bag_format import BagError
from .reader import Bag, open_bag, read_messages
from .writer import BagWriter

__all__ = ['Bag', 'BagError', 'BagWriter', 'open_bag', 'read_messages']
