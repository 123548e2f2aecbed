"""The delta node's core (the seed's GetDelta): samples in, deltas out.

delta_k = p_k - p_(k-1); the first, delta_0, is from the tip's position when
tracing starts to sample 0. Samples are kept by index, so a sample that comes
again (after a lost delta) gives the same delta again; sample 0 coming again
is measured from the tip again, which has not moved while its delta was lost.
"""

import numpy as np


class DeltaMaker:

    def __init__(self, offset=(0.0, 0.0, 0.0)):
        self.offset = np.asarray(offset, dtype=float)  # constant offset added to the path [m]
        self.samples: dict[int, np.ndarray] = {}
        self.start_tip: np.ndarray | None = None

    def reset(self) -> None:
        self.samples.clear()
        self.start_tip = None

    def sample(self, index: int, position, tip_now=None) -> np.ndarray | None:
        """The delta that leads to sample `index` at `position` (3,) [m], or None if the
        previous sample (or, for sample 0, the tip) is unknown."""
        p = np.asarray(position, dtype=float) + self.offset
        if index == 0:  # a trace starts (or sample 0 comes again): from the tip as it is now
            if tip_now is None:
                return None
            self.start_tip = np.asarray(tip_now, dtype=float).copy()
            self.samples = {0: p}
            return p - self.start_tip
        previous = self.samples.get(index - 1)
        if previous is None:
            return None
        self.samples[index] = p
        if index - 2 in self.samples:
            del self.samples[index - 2]  # keep memory bounded: two samples suffice
        return p - previous
