"""The exceptions of eyerobot_kinematics.

Both are ValueErrors, so a caller that only wants "this input is no good" can
catch ValueError; a controller that must tell a bad message from a target the
robot cannot reach catches them apart.
"""


class InvalidInput(ValueError):
    """Input that is not a valid argument: NaN or inf, a wrong shape, not a number."""


class UnreachableTarget(ValueError):
    """A target that no configuration within the robot's limits reaches.

    `violations` lists the limits that the nearest solution breaks (empty when the
    target is geometrically impossible, e.g. a needle direction the robot cannot
    take); `indices` says which entries of a batch failed (empty for one target).
    """

    def __init__(self, message: str, violations=(), indices=()):
        super().__init__(message)
        self.violations = tuple(violations)
        self.indices = tuple(indices)
