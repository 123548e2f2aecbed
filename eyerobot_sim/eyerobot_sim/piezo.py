"""Stick-slip piezo positioners: whole coarse steps, a fine mode, load and slip.

All actuators at once (numpy arrays, one entry each); no ROS, no PyBullet. The model
(docs/physics.md, 'Piezo actuators'), per period dt and actuator, with e = target - x:

- a load beyond the holding force, |F| > F_hold, makes the slider slip in the load's
  direction at slip_speed; nothing else happens that period;
- far from the target (|e| > fine_range) the drive makes coarse steps towards it, as
  many as its step clock allows (steps at max_speed / step, at most max_step_rate,
  whole steps only) and never one that starts within fine_range. Each step is
  step * (1 + spread * u), u uniform in [-1, 1], times (1 - asymmetry) backwards,
  times (1 - F_against / F_block) for an axial load against the motion;
- near the target it scans (fine mode): it moves straight towards the target at up to
  max_speed and stops on the fine resolution's grid.
A drive whose load factor is 0 (an opposing load at the blocking force) stalls.
"""

from dataclasses import dataclass

import numpy as np

from .physics_model import PiezoModel


@dataclass(frozen=True)
class PiezoReport:
    """What a period did, per actuator."""

    steps: np.ndarray    # (n,) coarse steps made
    fine: np.ndarray     # (n,) bool: in fine (scan) mode
    stalled: np.ndarray  # (n,) bool: wanted to move, could not (load at the blocking force)
    slipped: np.ndarray  # (n,) bool: slipped under a load beyond the holding force


class StickSlipActuators:
    """n stick-slip positioners with their own speed limits, seeded."""

    def __init__(self, model: PiezoModel, max_speed_mps, positions, seed: int = 0):
        self.model = model
        self.max_speed = np.asarray(max_speed_mps, dtype=float).copy()
        self.positions = np.asarray(positions, dtype=float).copy()
        if self.max_speed.shape != self.positions.shape or self.positions.ndim != 1:
            raise ValueError('max_speed_mps and positions need one value per actuator')
        self._rng = np.random.default_rng(seed)
        self._credit = np.zeros_like(self.positions)  # steps the step clock allows now

    @property
    def count(self) -> int:
        return len(self.positions)

    def _check(self, values, name: str) -> np.ndarray:
        array = np.asarray(values, dtype=float)
        if array.shape != self.positions.shape or not np.all(np.isfinite(array)):
            raise ValueError(f'{name} must be {self.count} finite values, got {values!r}')
        return array

    def step(self, targets, dt: float, loads=None) -> PiezoReport:
        """One period of dt [s] towards `targets` [m] under axial `loads` [N] (along +x
        of each actuator; default none)."""
        m = self.model
        targets = self._check(targets, 'targets')
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be > 0, got {dt!r}')
        loads = np.zeros(self.count) if loads is None else self._check(loads, 'loads')
        error = targets - self.positions
        direction = np.sign(error)
        slipped = np.abs(loads) > m.holding_force_n
        # The axial load against the motion shrinks the steps (and helps them along).
        factor = np.clip(1.0 + direction * loads / m.blocking_force_n, 0.0, 2.0)
        fine = (np.abs(error) <= m.fine_range_m) & ~slipped
        coarse = ~fine & ~slipped & (direction != 0)
        stalled = (factor == 0.0) & (direction != 0) & ~slipped
        move = np.zeros(self.count)

        # Coarse: the step clock gives max_speed / step steps a second (at most the rate),
        # never more than one step banked between periods.
        per_period = np.minimum(self.max_speed / m.step_m, m.max_step_rate_hz) * dt
        self._credit = np.where(coarse, np.minimum(self._credit + per_period,
                                                   np.maximum(per_period, 1.0)), 0.0)
        issued = np.where(coarse & ~stalled, np.floor(self._credit + 1e-9), 0).astype(int)
        steps_made = np.zeros(self.count, dtype=int)
        if issued.any():
            most = int(issued.max())
            u = self._rng.uniform(-1.0, 1.0, size=(self.count, most))
            sizes = m.step_m * (1.0 + m.step_spread * u)
            sizes *= np.where(direction < 0, 1.0 - m.asymmetry, 1.0)[:, None] * factor[:, None]
            before = np.abs(error)[:, None] - np.cumsum(sizes, axis=1) + sizes  # |e| at start
            taken = (np.arange(most)[None, :] < issued[:, None]) & (before > m.fine_range_m)
            steps_made = taken.sum(axis=1)
            move += direction * (sizes * taken).sum(axis=1)
            self._credit -= steps_made

        # Fine: straight to the target within the speed limit, on the resolution's grid.
        scan = fine & ~stalled
        if scan.any():
            reach = np.clip(error, -self.max_speed * dt, self.max_speed * dt)
            end = self.positions + reach
            if m.fine_resolution_m > 0:
                end = np.round(end / m.fine_resolution_m) * m.fine_resolution_m
            move = np.where(scan, end - self.positions, move)

        move = np.where(slipped, np.sign(loads) * m.slip_speed_mps * dt, move)
        self.positions = self.positions + move
        return PiezoReport(steps_made, fine, stalled, slipped)
