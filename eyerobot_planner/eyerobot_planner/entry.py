"""The entry plan of the seed's section VI: align, translate, insert.

`entry_plan` goes from the current joints to the tip `depth_m` past the RCM in four
phases (retract, align the PCJMs with the trocar axis, translate the stages onto it,
insert along it); `retract_plan` is the way out, the entry in reverse (pivot about the
RCM onto the axis, withdraw, retract). Each waypoint carries the time it takes at the
actuators' speed limits, and every phase is checked for contacts before the plan is
returned. The phases: docs/architecture.md, "eyerobot_planner".
"""

from dataclasses import dataclass, replace

import numpy as np

from eyerobot_kinematics import (
    RobotModel,
    Scene,
    SceneFileError,
    UnreachableTarget,
    actuators_to_joints,
    as_float_array,
    check_limits,
    default_model,
    forward,
    joints_to_actuators,
    rcm_inverse,
    trocar_alignment,
)
from eyerobot_kinematics.contacts import TROCAR, contacts_at

DEFAULT_CLEARANCE_M = 1e-3
DEFAULT_DEPTH_M = 3e-3
DEFAULT_INSERTION_SPEED_MPS = 2e-3
# A needle this close to fully retracted counts as retracted [m]: a pose read by noisy
# sensors (nanometres) needs no retract step of its own.
RETRACTED_WITHIN_M = 1e-6
# Configurations checked for contacts along each phase.
CHECKS_PER_PHASE = 50
RETRACT, ALIGN, TRANSLATE, INSERT = 'retract', 'align', 'translate', 'insert'
PIVOT, WITHDRAW = 'pivot', 'withdraw'
# Steps of the pivot onto the trocar axis: between two, the actuators move linearly and
# the needle line leaves the RCM by about (angle / steps)^2 / 8 of the tip's distance.
PIVOT_STEPS = 20


class EntryError(UnreachableTarget):
    """No entry plan from here: says which step fails and why."""


@dataclass(frozen=True)
class Waypoint:
    """Reach joints `q` (6,) at the end of phase `phase`, taking `duration_s`."""

    phase: str
    q: np.ndarray
    duration_s: float


def _duration(q_from, q_to, model: RobotModel) -> float:
    """Time to move linearly in actuator space at the actuators' speed limits [s]."""
    travel = np.abs(joints_to_actuators(q_to, model) - joints_to_actuators(q_from, model))
    return float(np.max(travel / model.actuator_max_speed))


def _check_phase(phase: str, q_from, q_to, scene: Scene, model: RobotModel,
                 what: str = 'entry', allowed=()) -> None:
    a_from, a_to = joints_to_actuators(q_from, model), joints_to_actuators(q_to, model)
    for s in np.linspace(0.0, 1.0, CHECKS_PER_PHASE):
        q = actuators_to_joints(a_from + s * (a_to - a_from), model)
        touching = [c for c in contacts_at(q, scene, model) if c.body not in allowed]
        if touching:
            where = ', '.join(f'{c.body} ({c.depth * 1e6:.1f} um deep)' for c in touching)
            raise EntryError(f'{what} step {phase!r} would touch the {where}')


def entry_plan(q_now, scene: Scene, model: RobotModel | None = None,
               clearance_m: float = DEFAULT_CLEARANCE_M, depth_m: float = DEFAULT_DEPTH_M,
               insertion_speed_mps: float = DEFAULT_INSERTION_SPEED_MPS,
               trocar_points=None) -> list[Waypoint]:
    """The waypoints that take the needle from `q_now` through the trocar.

    `trocar_points` (outer, inner) in base [m] override the scene's trocar.
    Raises EntryError (an UnreachableTarget) when there is no safe plan.
    """
    m = model or default_model()
    q = as_float_array(q_now, (6,), 'q_now').copy()
    if q.shape != (6,):
        raise EntryError('q_now must be one configuration (6,)')
    if not (clearance_m > 0 and depth_m > 0 and insertion_speed_mps > 0):
        raise EntryError('clearance_m, depth_m and insertion_speed_mps must be > 0')
    if trocar_points is not None:
        outer, inner = (as_float_array(p, (3,), 'trocar point') for p in trocar_points)
        scene = _scene_with_trocar(scene, outer, inner)
    outer, inner, axis = scene.trocar_outer, scene.trocar_inner, scene.trocar_axis
    check_limits(q, m, what='the current configuration')
    tip = forward(q, m)[:3, 3]
    if np.linalg.norm(tip - scene.eye_centre) < scene.eye_radius:
        raise EntryError('the tip is already inside the eye: no entry to plan')
    waypoints = []

    def go(phase: str, target: np.ndarray, duration: float | None = None) -> None:
        check_limits(target, m, what=f'entry step {phase!r}')
        _check_phase(phase, q, target, scene, m)
        waypoints.append(Waypoint(phase, target.copy(),
                                  duration if duration is not None else _duration(q, target, m)))
        q[:] = target

    retracted = m.joint_lower[4]
    if q[4] > retracted + RETRACTED_WITHIN_M:
        go(RETRACT, np.array([*q[:4], retracted, q[5]]))
    alignment = trocar_alignment(outer, inner, m)
    go(ALIGN, np.array([q[0], alignment.q1, q[2], alignment.q3, q[4], q[5]]))
    # Translate: the stages move the tip in base y (q2) and z (q0); put it on the axis
    # where the axis crosses the tip's plane x = const.
    tip = forward(q, m)[:3, 3]
    t = (tip[0] - outer[0]) / axis[0]  # axis parameter of that crossing [m], from outer
    if t > -clearance_m:
        raise EntryError(f'with the needle retracted the tip would be {t * 1e3:.3f} mm past the '
                         f"trocar's outer end on its axis; it must stay {clearance_m * 1e3:.3f} "
                         'mm before it: the robot cannot retract clear of this trocar')
    on_axis = outer + t * axis
    go(TRANSLATE, np.array([q[0] + on_axis[2] - tip[2], q[1], q[2] + on_axis[1] - tip[1],
                            q[3], q[4], q[5]]))
    insertion = (np.linalg.norm(inner - outer) + depth_m) - t  # from t to past the RCM [m]
    go(INSERT, np.array([*q[:4], q[4] + insertion, q[5]]), insertion / insertion_speed_mps)
    return waypoints


def retract_plan(q_now, scene: Scene, model: RobotModel | None = None,
                 clearance_m: float = DEFAULT_CLEARANCE_M,
                 insertion_speed_mps: float = DEFAULT_INSERTION_SPEED_MPS) -> list[Waypoint]:
    """The waypoints that take the needle from inside the eye out through the trocar
    (pivot, withdraw, retract: the module's docstring). Raises EntryError when there
    is no safe way out from `q_now`."""
    m = model or default_model()
    q = as_float_array(q_now, (6,), 'q_now').copy()
    if q.shape != (6,):
        raise EntryError('q_now must be one configuration (6,)')
    if not (clearance_m > 0 and insertion_speed_mps > 0):
        raise EntryError('clearance_m and insertion_speed_mps must be > 0')
    check_limits(q, m, what='the current configuration')
    tip = forward(q, m)[:3, 3]
    if np.linalg.norm(tip - scene.eye_centre) >= scene.eye_radius:
        raise EntryError('the tip is not inside the eye: nothing to retract')
    rcm, axis = scene.trocar_inner, scene.trocar_axis
    radius = float(np.linalg.norm(tip - rcm))
    if float(np.dot(tip - rcm, axis)) <= 0:
        raise EntryError('the tip is not past the RCM: retract it by hand')
    waypoints = []

    def go(phase: str, target: np.ndarray, duration: float | None = None,
           allowed=()) -> None:
        check_limits(target, m, what=f'retract step {phase!r}')
        _check_phase(phase, q, target, scene, m, 'retract', allowed)
        waypoints.append(Waypoint(phase, target.copy(),
                                  duration if duration is not None else _duration(q, target, m)))
        q[:] = target

    start = (tip - rcm) / radius
    for k in range(1, PIVOT_STEPS + 1):
        direction = (1 - k / PIVOT_STEPS) * start + (k / PIVOT_STEPS) * axis
        direction /= np.linalg.norm(direction)
        try:
            target = rcm_inverse(rcm + radius * direction, rcm, roll=q[5], model=m,
                                 check=False)
        except UnreachableTarget as error:
            raise EntryError(f"retract step 'pivot': {error}") from None
        go(PIVOT, target, allowed=(TROCAR,))
    # The tip from radius past the RCM to clearance_m before the outer end: q4 only.
    withdrawal = radius + float(np.linalg.norm(rcm - scene.trocar_outer)) + clearance_m
    go(WITHDRAW, np.array([*q[:4], q[4] - withdrawal, q[5]]), withdrawal / insertion_speed_mps)
    retracted = m.joint_lower[4]
    if q[4] > retracted + RETRACTED_WITHIN_M:
        go(RETRACT, np.array([*q[:4], retracted, q[5]]))
    return waypoints


def _scene_with_trocar(scene: Scene, outer: np.ndarray, inner: np.ndarray) -> Scene:
    try:
        return replace(scene, trocar_outer=outer, trocar_inner=inner,
                       source='the given trocar points')
    except SceneFileError as error:
        raise EntryError(str(error)) from None
