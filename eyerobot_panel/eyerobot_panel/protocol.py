"""What the panel's page and its server say to each other, with no ROS: the commands the
page may send (each checked here, on the server), and the geometry of the two views.

JSON text frames on the WebSocket `/ws`: the page sends commands, each with an `id` the
answer carries back; the server sends a `hello` with the views' fixed geometry, then
states of what changed about 25 times a second. The messages, field by field:
docs/architecture.md, "eyerobot_panel".
"""

import json
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from eyerobot_kinematics import Scene

MM = 1e-3
UM = 1e-6
TRIGGERS = ('enter', 'trace', 'hold', 'resume', 'stop', 'retract')
SHAPES = ('square', 'circle', 'heart')  # the seed's three
OPS = (*TRIGGERS, 'shape', 'jog', 'manual')
MAX_MESSAGE_BYTES = 1 << 20    # a shape file of the seed's format is a few kB
MAX_FILENAME_BYTES = 200       # of an uploaded file's name, in UTF-8 (a file system's: 255)
SHOWN_CHARACTERS = 80          # of a refused value, in the refusal
MAX_JOG_UM = 1000.0            # the controller's max_manual_delta_m default: 1 mm
MAX_COMMANDS_PER_S = 20        # from one page
SERIES_RATE_HZ = 50.0          # points of the rolling plots, at most this many a second
TRACE_STEP_MM = 0.002          # a traced point is kept when the tip moved this far
SERIES_WINDOW_S = 20.0         # what a page's rolling plots show, in sim time
MAX_TRACE_POINTS = 50_000      # the trace so far kept for late pages


class ProtocolError(ValueError):
    """A message the server does not carry out, with the reason (and its id, if any)."""

    def __init__(self, text: str, id_: int | None = None):
        super().__init__(text)
        self.id = id_


@dataclass(frozen=True)
class Command:
    id: int
    op: str
    name: str = ''          # shape: a built-in name
    file_text: str = ''     # shape: the text of an uploaded shape file
    filename: str = ''
    delta_um: tuple[float, float, float] = (0.0, 0.0, 0.0)  # jog, in base
    on: bool = False        # manual: manual moves on (True) or off


def parse_command(text) -> Command:
    """A page's message as a Command; ProtocolError with the reason if it is not one."""
    if not isinstance(text, str):
        raise ProtocolError('commands are JSON text frames')
    if len(text.encode('utf-8', 'replace')) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f'a message of more than {MAX_MESSAGE_BYTES} bytes')
    try:
        message = json.loads(text)
    except ValueError as error:
        raise ProtocolError(f'not JSON: {error}') from None
    except RecursionError:
        raise ProtocolError('not JSON: nested too deeply') from None
    if not isinstance(message, dict):
        raise ProtocolError('a command is a JSON object with "id" and "op"')
    id_ = message.get('id')
    if isinstance(id_, bool) or not isinstance(id_, int) or not 0 <= id_ < 2 ** 53:
        raise ProtocolError('"id" must be an integer in [0, 2^53)')
    op = message.get('op')
    if op not in OPS:
        raise ProtocolError(f'unknown op {_cut(repr(op))}; expected one of {", ".join(OPS)}',
                            id_)
    allowed = {'id', 'op'} | {'shape': {'name', 'file', 'filename'},
                              'jog': {'dx_um', 'dy_um', 'dz_um'},
                              'manual': {'on'}}.get(op, set())
    extra = sorted(set(message) - allowed)
    if extra:
        raise ProtocolError(f'{op}: unknown field(s) {_cut(", ".join(extra))}', id_)
    if op in TRIGGERS:
        return Command(id_, op)
    if op == 'shape':
        return _shape(message, id_)
    if op == 'manual':
        if not isinstance(message.get('on'), bool):
            raise ProtocolError('manual: "on" must be true or false', id_)
        return Command(id_, 'manual', on=message['on'])
    return _jog(message, id_)


def _shape(message: dict, id_: int) -> Command:
    name, text = message.get('name'), message.get('file')
    if (name is None) == (text is None):
        raise ProtocolError('shape: give "name" (a built-in shape) or "file" (its text)', id_)
    if name is not None:
        if name not in SHAPES:
            raise ProtocolError(f'shape: unknown shape {_cut(repr(name))}; expected one of '
                                f'{", ".join(SHAPES)} or a file', id_)
        return Command(id_, 'shape', name=name)
    filename = message.get('filename', 'shape.txt')
    if not isinstance(text, str) or not text.strip() or _utf8(text) is None:
        raise ProtocolError('shape: "file" must be the text of a shape file', id_)
    name = _utf8(filename) if isinstance(filename, str) else None
    if name is None or len(name) > MAX_FILENAME_BYTES or not filename.isprintable():
        raise ProtocolError('shape: "filename" must be a short text', id_)  # (one line)
    return Command(id_, 'shape', file_text=text, filename=filename)


def _cut(text: str) -> str:
    """What a refusal shows of the page's text: at most SHOWN_CHARACTERS of it."""
    return text if len(text) <= SHOWN_CHARACTERS else text[:SHOWN_CHARACTERS - 3] + '...'


def _utf8(text: str) -> bytes | None:
    """The text as UTF-8; None if it cannot be (JSON may carry a lone surrogate)."""
    try:
        return text.encode('utf-8')
    except UnicodeEncodeError:
        return None


def _jog(message: dict, id_: int) -> Command:
    values = []
    for key in ('dx_um', 'dy_um', 'dz_um'):
        value = message.get(key, 0)
        try:
            number = math.nan if isinstance(value, bool) or not isinstance(value, int | float) \
                else float(value)
        except OverflowError:  # an integer beyond any float
            number = math.inf
        if not math.isfinite(number):
            raise ProtocolError(f'jog: "{key}" must be a finite number of um', id_)
        values.append(number)
    size = math.sqrt(sum(v * v for v in values))
    if size == 0:
        raise ProtocolError('jog: no move (dx_um, dy_um and dz_um are all 0)', id_)
    if size > MAX_JOG_UM:
        raise ProtocolError(f'jog: the move is {size:.1f} um long; at most {MAX_JOG_UM:g} um',
                            id_)
    return Command(id_, 'jog', delta_um=tuple(values))


class RateLimit:
    """At most `per_s` events in any second."""

    def __init__(self, per_s: int = MAX_COMMANDS_PER_S):
        self.per_s, self._times = per_s, []

    def allow(self, now: float) -> bool:
        self._times = [t for t in self._times if now - t < 1.0]
        if len(self._times) >= self.per_s:
            return False
        self._times.append(now)
        return True


class Views:
    """The fixed geometry of the two views and the projection of points into them [mm]."""

    def __init__(self, scene: Scene):
        self.scene = scene

    def plane(self, points) -> np.ndarray:
        """Points (..., 3) in base [m] to the drawing plane's (x, y) [mm]."""
        return self.scene.base_to_plane(points)[..., :2] / MM

    def plane3(self, points) -> np.ndarray:
        """Points (..., 3) in base [m] to (x, y, h): the plane's and along its normal [mm]."""
        return self.scene.base_to_plane(points) / MM

    def side(self, points) -> np.ndarray:
        """Points (..., 3) in base [m] to the side view's (h, y) [mm]."""
        p = self.scene.base_to_plane(points) / MM
        return np.stack([p[..., 2], p[..., 1]], axis=-1)

    def hello(self) -> dict:
        s = self.scene
        centre = self.side(s.eye_centre)
        return {
            'plane': {'eye_centre': _round(self.plane(s.eye_centre)),
                      'safe_radius_mm': s.safe_radius / MM},
            'side': {'eye_centre': _round(centre), 'eye_radius_mm': s.eye_radius / MM,
                     'inner_radius_mm': s.inner_radius / MM,
                     'safe_radius_mm': s.safe_radius / MM,
                     'trocar': [_round(self.side(s.trocar_outer)),
                                _round(self.side(s.trocar_inner))],
                     'rcm': _round(self.side(s.rcm_point))},
        }


def _round(point) -> list[float]:
    return [round(float(v), 6) for v in np.asarray(point).ravel()]


@dataclass
class Series:
    """The rolling plots' points, at most `rate_hz` a second; `take()` gives the new ones,
    `history()` the last `window_s`."""

    rate_hz: float = SERIES_RATE_HZ
    keys: tuple[str, ...] = ('tip_error_um', 'rcm_error_um', 'force_mn')
    window_s: float = SERIES_WINDOW_S
    _new: list = field(default_factory=list)
    _all: deque = field(default_factory=deque)
    _last_t: float = -math.inf

    def add(self, t: float, **values) -> bool:
        if t < self._last_t:  # time went back: a new run (or a restarted simulator)
            self._last_t = -math.inf
            self._all.clear()
        if t - self._last_t < 1.0 / self.rate_hz - 1e-9:  # (sums of periods round)
            return False
        self._last_t = t
        point = (round(t, 6), *(None if (v := values.get(key)) is None or not math.isfinite(v)
                                else round(v, 6) for key in self.keys))
        self._new.append(point)
        self._all.append(point)
        while self._all and self._all[0][0] < t - self.window_s:
            self._all.popleft()
        return True

    def _columns(self, points) -> dict:
        if not points:
            return {}
        return {key: [p[k] for p in points] for k, key in enumerate(('t', *self.keys))}

    def take(self) -> dict:
        new, self._new = self._new, []
        return self._columns(new)

    def history(self) -> dict:
        return self._columns(list(self._all))


@dataclass
class Trace:
    """The tip's path in the drawing plane, a point kept when it moved `step_mm`;
    `take()` gives the new ones, `history()` the whole (its last MAX_TRACE_POINTS)."""

    step_mm: float = TRACE_STEP_MM
    _new: list = field(default_factory=list)
    _all: deque = field(default_factory=lambda: deque(maxlen=MAX_TRACE_POINTS))
    _last: tuple | None = None

    def add(self, xy) -> bool:
        x, y = (float(v) for v in xy)
        if self._last is not None and math.hypot(x - self._last[0], y - self._last[1]) < \
                self.step_mm:
            return False
        self._last = (x, y)
        point = [round(x, 5), round(y, 5)]
        self._new.append(point)
        self._all.append(point)
        return True

    def take(self) -> list:
        new, self._new = self._new, []
        return new

    def history(self) -> list:
        return list(self._all)
