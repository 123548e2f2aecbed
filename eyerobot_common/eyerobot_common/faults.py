"""Fault injection for tests of the handshake: drop a given share of what a node sends.

A node with the parameter `drop_share` > 0 passes each outgoing message of the
handshake (samples, deltas, requests) through `Dropper.keep()`; the seeded
random choice makes a run repeatable. 0 (the default) drops nothing.
"""

import math
import random


class Dropper:

    def __init__(self, share: float = 0.0, seed: int = 0):
        if not (isinstance(share, int | float) and math.isfinite(share) and 0 <= share < 1):
            raise ValueError(f'drop_share must be in [0, 1), got {share!r}')
        self.share = float(share)
        self._random = random.Random(seed)
        self.dropped = 0

    def keep(self) -> bool:
        """False for the messages to drop."""
        if self.share and self._random.random() < self.share:
            self.dropped += 1
            return False
        return True
