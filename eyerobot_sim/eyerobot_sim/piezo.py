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
        self._constants_model = self._constants_dt = None  # of _constants_now (step_floats)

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

    def _constants(self, dt: float) -> tuple:
        """The model's numbers and, per drive, the coarse steps a period of `dt` [s]
        allows (at most the rate) and the most banked (at least one), worked out once per
        model and dt: the same values step_floats would compute each time."""
        m = self.model
        if self._constants_model is not m or self._constants_dt != dt:
            per_period = [min(speed / m.step_m, m.max_step_rate_hz) * dt
                          for speed in self._max_speed]
            self._constants_model, self._constants_dt = m, dt
            self._constants_now = (m.step_m, m.step_spread, m.asymmetry, m.fine_range_m,
                                   m.fine_resolution_m, m.blocking_force_n, m.slip_speed_mps,
                                   per_period, [max(p, 1.0) for p in per_period],
                                   [speed * dt for speed in self._max_speed])
        return self._constants_now

    def step_floats(self, targets: list[float], dt: float, loads: list[float]):
        """`step` on plain floats the caller has checked (n finite targets and loads,
        dt > 0): the simulator's inner loop, which calls it every physics step. Returns
        the report's four lists (steps made, fine, stalled, slipped)."""
        (step_m, step_spread, asymmetry, fine_range, resolution, blocking, slip_speed,
         per_period, most_banked, reach_most) = self._constants(dt)
        # Plain floats, one actuator at a time: for five drives a period, numpy's cost
        # per call is many times the arithmetic (bench/sim.py).
        positions, credit, holding, blocked = self._positions, self._credit, self._holding, \
            self._blocked
        n = len(positions)
        # min(a, b) and max(a, b) written out below (b if b < a else a, b if b > a else a):
        # the same values, ties included, without a call each.
        fine, stalled, slipped, moves = [], [], [], []
        coarse_drives = []  # (i, error, direction, factor, issued) of the drives that step
        for i in range(n):
            error = targets[i] - positions[i]
            direction = (error > 0) - (error < 0)
            load = loads[i]
            slips = abs(load) > holding[i]
            # The axial load against the motion shrinks the steps (and helps them along).
            if blocked[i]:
                factor = 0.0
            else:  # min(max(1 + direction load / blocking, 0), 2)
                factor = 1.0 + direction * load / blocking
                factor = 0.0 if 0.0 > factor else factor
                factor = 2.0 if 2.0 < factor else factor
            in_fine = abs(error) <= fine_range and not slips
            stalls = factor == 0.0 and direction != 0 and not slips
            slipped.append(slips)
            fine.append(in_fine)
            stalled.append(stalls)
            move = 0.0
            if slips:
                move = math.copysign(slip_speed * dt, load)
                credit[i] = 0.0
            elif in_fine:
                credit[i] = 0.0
                if not stalls:
                    # Fine: straight to the target within the speed limit, on the
                    # resolution's grid.
                    most = reach_most[i]
                    reach = -most if -most > error else error
                    reach = most if most < reach else reach
                    end = positions[i] + reach
                    if resolution > 0:
                        end = round(end / resolution) * resolution
                    move = end - positions[i]
            elif direction != 0:
                # Coarse: the step clock gives max_speed / step steps a second (at most the
                # rate), never more than one step banked between periods.
                banked = credit[i] + per_period[i]
                banked = credit[i] = most_banked[i] if most_banked[i] < banked else banked
                if not stalls:
                    issued = math.floor(banked + 1e-9)
                    if issued > 0:
                        coarse_drives.append((i, error, direction, factor, issued))
            else:
                credit[i] = 0.0
            moves.append(move)
        steps_made = [0] * n
        if coarse_drives:
            most = max(drive[4] for drive in coarse_drives)
            spread = self._rng.uniform(-1.0, 1.0, size=(n, most)).tolist()
            for i, error, direction, factor, issued in coarse_drives:
                scale = factor * (1.0 - asymmetry if direction < 0 else 1.0)
                left, moved, made = abs(error), 0.0, 0  # |e| at the start of each step
                for j in range(issued):
                    if left <= fine_range:  # never a step that starts within it
                        break
                    size = step_m * (1.0 + step_spread * spread[i][j]) * scale
                    moved += size
                    left -= size
                    made += 1
                moves[i] = direction * moved
                steps_made[i] = made
                credit[i] -= made
        self._positions = [p + d for p, d in zip(positions, moves, strict=True)]
        return steps_made, fine, stalled, slipped
