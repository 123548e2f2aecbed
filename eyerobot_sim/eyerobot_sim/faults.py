"""Faults of the real piezo robot, injected in the `realistic` simulator at a sim time.

A fault is one line, `KIND [ACTUATOR] at SECONDS [by VALUE...] [over SECONDS]`, several
joined by ';' (the sim node's `faults` parameter; `--set sim.faults=...` for the launcher
and the demo): e.g. `stall L2 at 1.5`, `sensor_jump L4 at 1.5 by 2e-4`, `trocar_shift at
1.5 by 0 1e-4 0`. Times are sim time since the start [s], values in m (rad for R6); stall
and slip are faults of the piezo drives L1..L5. Each kind and its model: docs/physics.md,
"Faults of the robot".
"""

import math
import re
from dataclasses import dataclass

from eyerobot_kinematics import ACTUATOR_NAMES

STALL, SLIP, SENSOR_FREEZE, SENSOR_JUMP, TROCAR_SHIFT, EYE_MOVE = (
    'stall', 'slip', 'sensor_freeze', 'sensor_jump', 'trocar_shift', 'eye_move')
KINDS = (STALL, SLIP, SENSOR_FREEZE, SENSOR_JUMP, TROCAR_SHIFT, EYE_MOVE)
PIEZO_FAULTS = (STALL, SLIP)
MOVES = (TROCAR_SHIFT, EYE_MOVE)  # by DX DY DZ [over SECONDS], no actuator
DEFAULT_SHIFT_TIME_S = 0.2  # trocar_shift, eye_move: how long the move takes [s]
_NUMBER = r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?'
_LINE = re.compile(
    rf'^(?P<kind>[a-z_]+)(?:\s+(?P<actuator>[LR]\d))?\s+at\s+(?P<at>{_NUMBER})'
    rf'(?:\s+by\s+(?P<by>{_NUMBER}(?:\s+{_NUMBER})*))?(?:\s+over\s+(?P<over>{_NUMBER}))?$')
USAGE = ("'KIND [ACTUATOR] at SECONDS [by VALUE...] [over SECONDS]', KIND one of "
         f"{', '.join(KINDS)}: e.g. 'stall L2 at 1.5', 'sensor_jump L4 at 1.5 by 2e-4', "
         "'trocar_shift at 1.5 by 0 1e-4 0'")


@dataclass(frozen=True)
class Fault:
    """One injected fault: what, of which actuator (index into ACTUATOR_NAMES, None for
    the trocar or the eye), from when [s], by how much (sensor_jump [m]; trocar_shift and
    eye_move (3,) [m]), over how long (trocar_shift, eye_move [s])."""

    kind: str
    actuator: int | None
    at_s: float
    by: tuple[float, ...] = ()
    over_s: float = 0.0

    def __str__(self) -> str:
        parts = [self.kind]
        if self.actuator is not None:
            parts.append(ACTUATOR_NAMES[self.actuator])
        parts.append(f'at {self.at_s:g}')
        if self.by:
            parts.append('by ' + ' '.join(f'{v:g}' for v in self.by))
        if self.kind in MOVES:
            parts.append(f'over {self.over_s:g}')
        return ' '.join(parts)


def parse_faults(text: str) -> tuple[Fault, ...]:
    """The faults of `text` (lines joined by ';'; '' for none), in order of time.
    Raises ValueError with the line and what is allowed."""
    faults = [parse_fault(line) for line in text.split(';') if line.strip()]
    return tuple(sorted(faults, key=lambda f: f.at_s))


def parse_fault(line: str) -> Fault:
    line = ' '.join(line.split())
    match = _LINE.match(line)
    if match is None:
        raise ValueError(f'fault {line!r} not understood; expected {USAGE}')
    kind, name = match['kind'], match['actuator']
    if kind not in KINDS:
        raise ValueError(f'fault {line!r}: unknown kind {kind!r}; expected one of '
                         f'{", ".join(KINDS)}')
    at_s = float(match['at'])
    by = tuple(float(v) for v in match['by'].split()) if match['by'] else ()
    over = match['over']
    if not (math.isfinite(at_s) and at_s >= 0) or not all(math.isfinite(v) for v in by):
        raise ValueError(f'fault {line!r}: the time must be >= 0 and every value finite')
    if kind in MOVES:
        if name is not None or len(by) != 3:
            raise ValueError(f"fault {line!r}: {kind} takes no actuator and 'by DX DY "
                             "DZ' [m]")
        over_s = DEFAULT_SHIFT_TIME_S if over is None else float(over)
        if not (math.isfinite(over_s) and over_s >= 0):
            raise ValueError(f"fault {line!r}: 'over' must be a time >= 0 [s]")
        return Fault(kind, None, at_s, by, over_s)
    if over is not None:
        raise ValueError(f"fault {line!r}: only trocar_shift and eye_move take 'over'")
    if name not in ACTUATOR_NAMES:
        raise ValueError(f'fault {line!r}: {kind} needs an actuator, one of '
                         f'{", ".join(ACTUATOR_NAMES)}')
    actuator = ACTUATOR_NAMES.index(name)
    if kind in PIEZO_FAULTS and actuator >= 5:
        raise ValueError(f'fault {line!r}: {kind} is a fault of the piezo drives L1..L5 (R6 '
                         'is an ideal servo)')
    if kind == SENSOR_JUMP and len(by) != 1:
        raise ValueError(f"fault {line!r}: sensor_jump needs 'by METRES' (rad for R6)")
    if kind != SENSOR_JUMP and by:
        raise ValueError(f"fault {line!r}: {kind} takes no 'by'")
    return Fault(kind, actuator, at_s, by)
