"""Control laws as plug-ins: how the controller turns a tip goal into set-points.

A law is a `ControlLaw`, known by its name: this package's three (`rcm`, `jacobian`,
`delta_ik`) and any other package's through the entry points of group
`eyerobot.control_laws`, or one registered in-process with `register` (an experiment, a
test). The controller's `law` picks one; the handshake, the watches, the set-point
shaping and the pacing are the same for every law. Writing one: docs/guides/control.md.
"""

import importlib.metadata

import numpy as np

from eyerobot_kinematics import (
    InvalidInput,
    actuators_to_joints,
    as_float_array,
    forward,
    inverse,
    jacobian,
    joints_to_actuators,
    rcm_inverse,
    rcm_inverse_floats,
)

ENTRY_POINT_GROUP = 'eyerobot.control_laws'
RCM, JACOBIAN, DELTA_IK = 'rcm', 'jacobian', 'delta_ik'


class ControlLaw:
    """A control law: subclass it, name it, override what differs from these defaults.

    Each method gets the controller (`eyerobot_control.control.Controller`) to read, not to
    change: `measured_q` (joints of the measured actuators, None until a state came),
    `setpoint_a` and `setpoint_tip` (the last set-point: actuators, tip in base [m]),
    `orientation` (R_base_tip kept while tracking), `inside_eye`, `roll()`, `scene`,
    `model`, `config` (ControllerConfig) and `period_s` (how long this period lasts [s]).
    """

    name = ''
    description = ''  # one line: what it does (help texts, the comparison's table)
    # It keeps the needle line through the trocar's RCM: the controller watches the RCM
    # error (max_rcm_error_m) and the demo judges its runs by their limits.
    holds_rcm = False
    # It steers the measured tip onto the goal itself, with no set-point reference of its
    # own: a goal is reached when the measured tip is within the tolerance (otherwise the
    # set-point must have arrived there too).
    steers_measured_tip = False

    def goal(self, controller, base: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """The tip goal [m, base] of `delta` from `base` (the last goal of the path, or the
        set-point for a manual move)."""
        return base + delta

    def solve(self, controller, tip: np.ndarray) -> np.ndarray:
        """The joints q (6,) for the tip set-point `tip` [m, base]; UnreachableTarget or
        InvalidInput if there are none. Default: the IK with the orientation kept."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = controller.orientation, tip
        return inverse(T, controller.model, check=False)

    def solve_floats(self, controller, tip: list[float]) -> list[float]:
        """`solve` on plain floats: the joints (6 floats) for the tip set-point `tip` (3
        floats). The controller's set-point shaping calls it every period; the default is
        `solve`'s answer, checked as 6 finite values (InvalidInput otherwise). A law may
        give the same on floats, faster (the rcm law does)."""
        q = as_float_array(self.solve(controller, np.array(tip)), (6,), 'q')
        if q.shape != (6,):
            raise InvalidInput(f'the law {self.name!r} solved a tip set-point to joints of '
                               f'shape {q.shape}, not (6,)')
        return q.tolist()

    def step(self, controller, goal: np.ndarray) -> np.ndarray | None:
        """This period's actuator set-points (6,) towards `goal`, or None (the default):
        the controller moves the tip set-point along the straight line to the goal within
        the tip's and the actuators' speed limits, by `solve`. Set-points a law returns
        are held to the actuators' speed step and limits by the controller all the same."""
        return None


class RcmLaw(ControlLaw):
    name = RCM
    description = 'the tip on the path, the needle through the RCM'
    holds_rcm = True

    def solve(self, controller, tip):
        if not controller.inside_eye:
            return super().solve(controller, tip)
        return rcm_inverse(tip, controller.scene.rcm_point, roll=controller.roll(),
                           model=controller.model, check=False)

    def solve_floats(self, controller, tip):
        # A law that derives from this one and solves its own way (the example law turns
        # the roll) is asked through its `solve`: the fast path is this law's only.
        if not controller.inside_eye or type(self).solve is not RcmLaw.solve:
            return super().solve_floats(controller, tip)
        return rcm_inverse_floats(tip, controller.scene.rcm_point.tolist(), controller.roll(),
                                  controller.model)


class JacobianLaw(ControlLaw):
    """The seed's inverse-Jacobian position control: the tip velocity v = K (goal -
    measured tip), at most max_tip_speed_mps, turned into joint rates with J^-1 at the
    measured joints (no rotation: [v; 0]) and integrated into the set-point. With the
    measurement's latency the gain K decides whether it overshoots
    (eyerobot_bringup.compare works out where)."""

    name = JACOBIAN
    description = "the seed's inverse-Jacobian position control"
    steers_measured_tip = True

    def step(self, controller, goal):
        config, model = controller.config, controller.model
        q_now = controller.measured_q
        v = config.jacobian_gain_per_s * (goal - forward(q_now, model)[:3, 3])
        speed = float(np.linalg.norm(v))
        if speed > config.max_tip_speed_mps:
            v *= config.max_tip_speed_mps / speed
        # K * dt <= 1 (checked for control_period_s) holds for a late period too: the law
        # never steps further than the error it sees.
        dt = config.control_period_s if controller.period_s == config.control_period_s \
            else min(controller.period_s, 1.0 / config.jacobian_gain_per_s)
        twist = np.concatenate([v * dt, np.zeros(3)])
        q = actuators_to_joints(controller.setpoint_a, model) + \
            np.linalg.solve(jacobian(q_now, model), twist)
        return joints_to_actuators(q, model)


class DeltaIkLaw(ControlLaw):
    name = DELTA_IK
    description = "the seed's first controller: FK of the measured joints + delta, IK"

    def goal(self, controller, base, delta):
        if controller.measured_q is None:
            return base + delta
        return forward(controller.measured_q, controller.model)[:3, 3] + delta


_registered: dict[str, ControlLaw] = {}
_loaded: dict[str, ControlLaw] | None = None


def register(law: ControlLaw) -> None:
    """Make `law` known in this process by its name (an experiment's, a test's law); a
    name already known is refused."""
    if not isinstance(law, ControlLaw) or not law.name:
        raise TypeError(f'a control law is a named ControlLaw, got {law!r}')
    if law.name in laws():
        raise ValueError(f'a control law named {law.name!r} is known already')
    _registered[law.name] = law


def _from_entry_points() -> dict[str, ControlLaw]:
    found: dict[str, ControlLaw] = {}
    for point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if point.name in found:
            raise RuntimeError(f'two control laws are named {point.name!r} (entry points of '
                               f'group {ENTRY_POINT_GROUP}): {point.value} and another')
        law = point.load()()
        if law.name != point.name:
            raise RuntimeError(f'the control law of entry point {point.name!r} '
                               f'({point.value}) is named {law.name!r}')
        found[point.name] = law
    return found


def _installed() -> dict[str, ControlLaw]:
    """The entry points' laws (read once): this package's first, in their order (also
    from a source tree pip did not install), then the others by name."""
    global _loaded
    if _loaded is None:
        found = _from_entry_points()
        _loaded = {law.name: found.pop(law.name, law)
                   for law in (RcmLaw(), JacobianLaw(), DeltaIkLaw())}
        _loaded.update(sorted(found.items()))
    return _loaded


def laws() -> dict[str, ControlLaw]:
    """Every known law by name: the entry points', then those registered."""
    return {**_installed(), **_registered}


def law_names() -> tuple[str, ...]:
    return tuple(laws())


def get(name: str) -> ControlLaw:
    """The law named `name`; ValueError naming the known ones if there is none. Cheap:
    the controller asks for its law each time it needs it."""
    law = _installed().get(name) or _registered.get(name)
    if law is None:
        raise ValueError(f'no control law {name!r}: the known ones are '
                         f'{", ".join(laws())}')
    return law
