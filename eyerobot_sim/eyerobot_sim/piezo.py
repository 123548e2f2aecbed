"""Stick-slip piezo positioners: whole coarse steps, a fine mode, load and slip.

All actuators at once (numpy arrays, one entry each); no ROS, no PyBullet. Per period:
slip under a load beyond the holding force, else coarse steps towards the target (fewer
and shorter against a load) and a fine scan near it; a load at the blocking force stalls.
The faults: a blocked drive (`block`) and a released slider (`release`). The model and
its numbers: docs/physics.md, "Piezo actuators".
"""

import math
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
        start = np.asarray(positions, dtype=float)
        if self.max_speed.shape != start.shape or start.ndim != 1:
            raise ValueError('max_speed_mps and positions need one value per actuator')
        self._positions = start.tolist()  # [m], plain floats: see step_floats
        self._rng = np.random.default_rng(seed)
        self._credit = [0.0] * len(self._positions)  # steps the step clock allows now
        self._max_speed = self.max_speed.tolist()
        self._holding = [model.holding_force_n] * len(self._positions)  # [N], per drive
        self._blocked = [False] * len(self._positions)

    def block(self, index: int) -> None:
        """A fault: drive `index` is blocked from now on (it stalls whatever its load)."""
        self._blocked[index] = True

    def release(self, index: int) -> None:
        """A fault: slider `index` loses its hold (holding force 0 from now on)."""
        self._holding[index] = 0.0

    @property
    def count(self) -> int:
        return len(self._positions)

    @property
    def positions(self) -> np.ndarray:
        """Where the sliders are (n,) [m]."""
        return np.array(self._positions)

    @property
    def position_list(self) -> list[float]:
        """The same as plain floats (a copy)."""
        return list(self._positions)

    def _check(self, values, name: str) -> list[float]:
        array = np.asarray(values, dtype=float)
        if array.shape != (self.count,) or not np.all(np.isfinite(array)):
            raise ValueError(f'{name} must be {self.count} finite values, got {values!r}')
        return array.tolist()

    def step(self, targets, dt: float, loads=None) -> PiezoReport:
        """One period of dt [s] towards `targets` [m] under axial `loads` [N] (along +x
        of each actuator; default none)."""
        targets = self._check(targets, 'targets')
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be > 0, got {dt!r}')
        loads = [0.0] * self.count if loads is None else self._check(loads, 'loads')
        steps_made, fine, stalled, slipped = self.step_floats(targets, dt, loads)
        return PiezoReport(np.array(steps_made), np.array(fine), np.array(stalled),
                           np.array(slipped))

    def step_floats(self, targets: list[float], dt: float, loads: list[float]):
        """`step` on plain floats the caller has checked (n finite targets and loads,
        dt > 0): the simulator's inner loop, which calls it every physics step. Returns
        the report's four lists (steps made, fine, stalled, slipped)."""
        m = self.model
        # Plain floats, one actuator at a time: for five drives a period, numpy's cost
        # per call is many times the arithmetic (bench/sim.py).
        positions, credit = self._positions, self._credit
        n = len(positions)
        moves, steps_made = [0.0] * n, [0] * n
        fine, stalled, slipped = [False] * n, [False] * n, [False] * n
        errors, directions, factors, issued = [0.0] * n, [0] * n, [0.0] * n, [0] * n
        for i in range(n):
            error = targets[i] - positions[i]
            direction = (error > 0) - (error < 0)
            slipped[i] = abs(loads[i]) > self._holding[i]
            # The axial load against the motion shrinks the steps (and helps them along).
            factor = 0.0 if self._blocked[i] else \
                min(max(1.0 + direction * loads[i] / m.blocking_force_n, 0.0), 2.0)
            fine[i] = abs(error) <= m.fine_range_m and not slipped[i]
            coarse = not fine[i] and not slipped[i] and direction != 0
            stalled[i] = factor == 0.0 and direction != 0 and not slipped[i]
            # Coarse: the step clock gives max_speed / step steps a second (at most the
            # rate), never more than one step banked between periods.
            per_period = min(self._max_speed[i] / m.step_m, m.max_step_rate_hz) * dt
            credit[i] = min(credit[i] + per_period, max(per_period, 1.0)) if coarse else 0.0
            if coarse and not stalled[i]:
                issued[i] = math.floor(credit[i] + 1e-9)
            errors[i], directions[i], factors[i] = error, direction, factor
        most = max(issued)
        if most > 0:
            spread = self._rng.uniform(-1.0, 1.0, size=(n, most)).tolist()
            for i in range(n):
                if issued[i] == 0:
                    continue
                scale = factors[i] * (1.0 - m.asymmetry if directions[i] < 0 else 1.0)
                left, moved = abs(errors[i]), 0.0  # |e| at the start of each step
                for j in range(issued[i]):
                    if left <= m.fine_range_m:  # never a step that starts within it
                        break
                    size = m.step_m * (1.0 + m.step_spread * spread[i][j]) * scale
                    moved += size
                    left -= size
                    steps_made[i] += 1
                moves[i] = directions[i] * moved
                credit[i] -= steps_made[i]
        for i in range(n):
            if slipped[i]:
                moves[i] = math.copysign(m.slip_speed_mps * dt, loads[i])
            elif fine[i] and not stalled[i]:
                # Fine: straight to the target within the speed limit, on the resolution's
                # grid.
                reach = min(max(errors[i], -self._max_speed[i] * dt), self._max_speed[i] * dt)
                end = positions[i] + reach
                if m.fine_resolution_m > 0:
                    end = round(end / m.fine_resolution_m) * m.fine_resolution_m
                moves[i] = end - positions[i]
        self._positions = [p + d for p, d in zip(positions, moves, strict=True)]
        return steps_made, fine, stalled, slipped
