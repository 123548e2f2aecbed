"""Set-point shaping: how far the set-points may move in one period. Each actuator within
a share of its top speed (the speed limit), the tip within max_tip_speed_mps, every
set-point within the actuator limits, and in realtime the set-point no further ahead of
the measured actuators than MAX_LEAD_PERIODS periods' motion (the lead limit).
"""

import math

import numpy as np

from eyerobot_kinematics import RobotModel, clip_float, joints_to_actuators_floats

from .config import REALTIME, ControllerConfig

# In realtime the set-points move each actuator at most 1 / LATE_SET_POINTS of
# actuator_speed_share of its top speed: a set-point late by a period reaches the simulator
# together with the next one, which it takes, so the actuators are asked for two periods'
# motion in one; at half the share that is still what they follow exactly (the piezos up
# to 0.6 of their top speed), and the needle stays on the RCM; at the full share the
# actuators of a PCJM would lag by different amounts and tilt the needle off it
# (eyerobot_control/test/test_control_timing.py).
LATE_SET_POINTS = 2.0
# In realtime the set-point may lead the measured actuators by at most this many periods'
# motion (at the speed above): a period's step is shrunk to keep it, and a period moves
# nothing while the set-point sent last leads by more. On time it leads by two or three
# (the state read is a period old, the piezos move in whole steps: no period of the
# tests' traces on time shrinks); more means that set-points came late or the robot fell
# behind, and steps sent on top would pile up into one jump when they all arrive.
MAX_LEAD_PERIODS = 3.0


class Shaper:
    """The speed and lead limits of one robot `model` under a controller's config."""

    def __init__(self, model: RobotModel, config: ControllerConfig):
        self.model = model
        self.configure(config)

    def configure(self, config: ControllerConfig) -> None:
        """How fast the set-points may move each actuator [m/s, rad/s] (`follow_speed`)
        and how far in one control period (`speed_step`): in realtime only
        1 / LATE_SET_POINTS of actuator_speed_share, so that set-points that arrive
        together still ask for no more than the actuators follow."""
        self.realtime = config.timing == REALTIME
        self.control_period_s = config.control_period_s
        self.follow_speed = self.model.actuator_max_speed * config.actuator_speed_share / \
            (LATE_SET_POINTS if self.realtime else 1.0)
        self.speed_step = self.follow_speed * config.control_period_s
        # As plain floats (towards, every period).
        self._speed_step = self.speed_step.tolist()
        self._follow_speed = self.follow_speed.tolist()
        self._lower = self.model.actuator_lower.tolist()
        self._upper = self.model.actuator_upper.tolist()

    def period_step(self, period_s: float) -> np.ndarray:
        """How far each actuator may move in a period of `period_s` [s]: actuator_speed_share
        of its top speed (in realtime 1 / LATE_SET_POINTS of it) for as long as the period
        lasted (in lockstep, always control_period_s)."""
        if period_s == self.control_period_s:
            return self.speed_step
        return self.follow_speed * period_s

    def speed_limited(self, a: np.ndarray, setpoint_a: np.ndarray,
                      period_s: float) -> np.ndarray:
        """Actuators `a` moved from `setpoint_a` by at most a period's speed step each."""
        step = self.period_step(period_s)
        return setpoint_a + np.clip(a - setpoint_a, -step, step)

    def within_limits(self, a: np.ndarray) -> np.ndarray:
        """Actuators `a` clipped to the actuator limits."""
        return np.clip(a, self.model.actuator_lower, self.model.actuator_upper)

    def lead(self, a: np.ndarray, measured_a: np.ndarray) -> float:
        """How far set-points `a` lead the measured actuators, in periods' motion at the
        set-points' speed (the most of any actuator)."""
        return float(np.max(np.abs(a - measured_a) / self.speed_step))

    def leads_too_far(self, setpoint_a: np.ndarray, measured_a: np.ndarray | None) -> bool:
        """Realtime: the set-point sent last leads by more than MAX_LEAD_PERIODS (this
        period waits for the robot)."""
        return measured_a is not None and self.lead(setpoint_a, measured_a) > MAX_LEAD_PERIODS

    def towards(self, goal: np.ndarray, setpoint_a: np.ndarray, setpoint_tip: np.ndarray,
                max_step_m: float, period_s: float, solve,
                measured_a: np.ndarray | None):
        """The period's step of the tip set-point along the straight line to `goal` (base
        [m]), at most `max_step_m` long and shrunk until each actuator keeps its speed
        limit (and in realtime the lead limit); `solve(tip)` gives the joints (6 floats)
        of a tip set-point (3 floats). (actuators, tip) of the new set-point, arrays; the
        old one if there is no step to make (there, or no time passed); None if no step
        keeps the lead (the period waits).

        On plain floats, value by value the arithmetic numpy would do on the arrays (the
        norm of three values is their sum of squares in order): the set-points are the
        same to the bit, at a fraction of numpy's cost per call on six values."""
        goal_floats, start = np.asarray(goal, dtype=float).tolist(), setpoint_tip.tolist()
        offset = [g - s for g, s in zip(goal_floats, start, strict=True)]
        distance = math.sqrt(offset[0] * offset[0] + offset[1] * offset[1] +
                             offset[2] * offset[2])
        step = min(distance, max_step_m)
        if distance == 0.0 or step <= 0.0:
            return setpoint_a, setpoint_tip
        # Realtime: nor may the set-point lead the measured actuators by more than
        # MAX_LEAD_PERIODS periods' motion (set-points that come late pile up otherwise).
        bound_lead = self.realtime and measured_a is not None
        setpoint, d = setpoint_a.tolist(), self.model.pcjm_spacing
        limit = self._speed_step if period_s == self.control_period_s else \
            [speed * period_s for speed in self._follow_speed]
        measured = measured_a.tolist() if bound_lead else None
        for _ in range(6 if bound_lead else 4):  # shrink until the limits are kept
            if step >= distance:
                tip, tip_array = goal_floats, goal
            else:
                share = step / distance
                tip = [s + o * share for s, o in zip(start, offset, strict=True)]
                tip_array = None
            a = joints_to_actuators_floats(solve(tip), d)
            excess = max(abs(x - s) / most for x, s, most in
                         zip(a, setpoint, limit, strict=True))
            if bound_lead:
                lead = max(abs(x - m) / most for x, m, most in
                           zip(a, measured, self._speed_step, strict=True))
                excess = max(excess, lead / MAX_LEAD_PERIODS)
            if excess <= 1.0 + 1e-9:
                break
            step /= excess * 1.05
        else:
            if bound_lead:  # no step keeps the lead: the period waits
                return None
            # speed_limited's, on floats
            a = [s + clip_float(x - s, -most, most) for x, s, most in
                 zip(a, setpoint, limit, strict=True)]
        return np.array([clip_float(x, low, high) for x, low, high in  # within_limits'
                         zip(a, self._lower, self._upper, strict=True)]), \
            np.array(tip) if tip_array is None else tip_array
