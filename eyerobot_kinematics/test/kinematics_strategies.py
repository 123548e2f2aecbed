"""Hypothesis strategies shared by the kinematics tests (a helper module, not a test)."""

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from eyerobot_kinematics import actuators_to_joints, default_model

MODEL = default_model()
# Stay a hair inside the travel so that round trips never sit on a limit.
_INSIDE = 1e-9


def actuator_vectors(batch: int | None = None):
    """Actuator vectors uniformly inside the travel of every actuator."""
    lower, upper = MODEL.actuator_lower + _INSIDE, MODEL.actuator_upper - _INSIDE
    unit = st.floats(0.0, 1.0, allow_nan=False)
    shape = (6,) if batch is None else (batch, 6)
    return hnp.arrays(np.float64, shape, elements=unit).map(
        lambda u: lower + u * (upper - lower))


def joint_vectors(batch: int | None = None):
    """Joint vectors whose actuators are all inside their travel."""
    return actuator_vectors(batch).map(actuators_to_joints)


batch_sizes = st.integers(1, 50)
