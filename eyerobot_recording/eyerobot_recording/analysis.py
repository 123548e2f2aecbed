"""The figures of a run, from its bag: how well the tip followed the plan and the RCM held.

    report(bag)   # samples planned and reached, tip error, RCM error, rate, drops

`analyse(bag)` reads what the report and the plot need in one pass (the plan, the
controller's statuses, the tip poses); the geometry helpers measure the tip against
the planned polyline and the needle line against the RCM point.
"""

import hashlib
import math
from dataclasses import dataclass, field
from datetime import UTC, datetime

import numpy as np

from eyerobot_common import graph
from eyerobot_common.messages import stamp_nanoseconds
from eyerobot_msgs.msg import ControllerStatus, TaskDelta

from .reader import (
    Bag,
    RawMessage,
    as_bag,
    decode,
    header_stamps_ns,
    iter_messages,
    pose_arrays,
)


def polyline_distance(points, vertices) -> np.ndarray:
    """Distance [m] of each point (N, 3) to the polyline through vertices (M, 3): the
    nearest point on any of its segments (M == 1: the distance to that vertex).

    Exact (the per-segment formula) but pruned: segments are grouped, each group in a
    bounding ball; a point is measured against a group only if the ball comes closer
    than the best distance found so far, so 100,000 points against thousands of
    segments take a fraction of a second.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(V) == 0:
        raise ValueError('polyline_distance needs at least one vertex')
    if len(V) == 1 or len(P) == 0:
        return np.linalg.norm(P - V[0], axis=-1)
    A, D = V[:-1], np.diff(V, axis=0)
    m = len(A)
    K = max(1, math.isqrt(m - 1) + 1)                 # segments per group
    G = -(-m // K)                                   # groups
    pad = G * K - m                                  # repeat the last segment to fill
    A = np.concatenate([A, np.repeat(A[-1:], pad, 0)])
    D = np.concatenate([D, np.repeat(D[-1:], pad, 0)])
    L2 = np.einsum('ij,ij->i', D, D)
    inv = np.divide(1.0, L2, out=np.zeros_like(L2), where=L2 > 0)
    gA, gD, ginv = A.reshape(G, K, 3), D.reshape(G, K, 3), inv.reshape(G, K)
    ends = np.concatenate([gA, gA[:, -1:] + gD[:, -1:]], axis=1)   # (G, K+1, 3) vertices
    centre = 0.5 * (ends.min(axis=1) + ends.max(axis=1))
    radius = np.linalg.norm(ends - centre[:, None], axis=-1).max(axis=1)
    slack = 1e-12  # [m], far above the rounding of the bounds (coordinates ~0.1 m)

    def to_groups(p, groups):
        """Distances (n,) of points p (n, 3) to the groups' segments (groups: (n,))."""
        w = p[:, None, :] - gA[groups]
        d = gD[groups]
        t = np.clip(np.einsum('nkj,nkj->nk', w, d) * ginv[groups], 0.0, 1.0)
        r = w - t[..., None] * d
        return np.sqrt(np.einsum('nkj,nkj->nk', r, r).min(axis=1))

    out = np.empty(len(P))
    block = max(1, (1 << 18) // max(G, K))
    for s in range(0, len(P), block):
        p = P[s:s + block]
        centre_distance = np.linalg.norm(p[:, None, :] - centre[None], axis=-1)   # (n, G)
        lower = np.maximum(centre_distance - radius[None], 0.0)
        first = np.argmin(centre_distance - radius[None], axis=1)
        best = to_groups(p, first)
        lower[np.arange(len(p)), first] = np.inf
        rows, groups = np.nonzero(lower <= best[:, None] + slack)
        for r0 in range(0, len(rows), block):
            rr, gg = rows[r0:r0 + block], groups[r0:r0 + block]
            np.minimum.at(best, rr, to_groups(p[rr], gg))
        out[s:s + block] = best
    return out


def segment_distance(points, starts, ends) -> np.ndarray:
    """Distance [m] of each point (N, 3) to its own segment from starts[i] to ends[i]
    (N, 3 each; a segment of length 0 is its point)."""
    P, A = np.asarray(points, dtype=np.float64), np.asarray(starts, dtype=np.float64)
    D = np.asarray(ends, dtype=np.float64) - A
    L2 = np.einsum('ij,ij->i', D, D)
    t = np.divide(np.einsum('ij,ij->i', P - A, D), L2, out=np.zeros_like(L2), where=L2 > 0)
    return np.linalg.norm(P - (A + np.clip(t, 0.0, 1.0)[:, None] * D), axis=-1)


def traced_segments(stamps, reached_stamps, reached_index, count: int) -> tuple:
    """For each stamp (N,) the planned samples (k, k + 1) being traced then: k the sample
    last reached at or before it (reached_stamps sorted, with their indices), k + 1 the
    one commanded next (k itself after the last). A stamp before any sample reached: -1."""
    last = np.searchsorted(np.asarray(reached_stamps), np.asarray(stamps), side='right') - 1
    k = np.where(last >= 0, np.asarray(reached_index)[np.maximum(last, 0)], -1)
    return k, np.minimum(k + 1, count - 1)


def needle_axes(quaternions) -> np.ndarray:
    """The z axes (N, 3) of orientations (x, y, z, w) (N, 4), normalised first (a zero
    quaternion gives NaN)."""
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    with np.errstate(invalid='ignore', divide='ignore'):
        x, y, z, w = np.moveaxis(np.where(norm > 0, q / norm, np.nan), -1, 0)
    return np.stack([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)], -1)


def line_distance(point, positions, quaternions) -> np.ndarray:
    """Distance [m] of `point` (3,) to each needle line position + t * z axis (N,)."""
    axes = needle_axes(quaternions)
    offset = np.asarray(point, dtype=np.float64) - np.asarray(positions).reshape(-1, 3)
    cross = np.cross(offset, axes)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.linalg.norm(cross, axis=-1) / np.linalg.norm(axes, axis=-1)


# --------------------------------------------------------------------------- analysis

# Trocar forces are judged against this [N]: in Gupta, Jensen and de Juan, "Surgical
# forces and tactile perception during retinal microsurgery" (MICCAI 1999), 75 % of the
# forces were below 7.5 mN, and surgeons felt few of those.
FORCE_THRESHOLD_N = 7.5e-3

@dataclass
class Analysis:
    """What report() and plot() are computed from (one read of the bag)."""

    start_ns: int | None
    end_ns: int | None
    planned: np.ndarray | None          # (M, 3) poses of the last planned_path [m]
    reached: int                        # distinct planner samples reached
    tip_topic: str | None               # sim/tip_pose, else measured_cp, else None
    pose_ns: np.ndarray                 # (N,) log times of the tip poses, sorted
    positions: np.ndarray               # (N, 3) [m]
    quaternions: np.ndarray             # (N, 4) (x, y, z, w)
    tracking: np.ndarray                # (N,) the last status stamped before: TRACKING
    tip_error: np.ndarray               # (N,) tracking error: to the segment being traced
    #                                     (the commanded sample's) [m]; NaN: not tracking
    path_distance: np.ndarray           # (N,) to the nearest point of the whole planned
    #                                     path [m]; NaN: not tracking
    rcm_error: np.ndarray               # (N,) RCM to the needle line [m]; NaN: not tracking
    status_count: int
    servo_count: int
    servo_span_s: float
    missing: list[str]                  # topics the figures needed and the bag lacks
    force_ns: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    #                                     (F,) log times of sim/trocar_force, sorted
    force_stamp_ns: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    force_n: np.ndarray = field(default_factory=lambda: np.empty(0))  # (F,) |force| [N]
    force_tracking: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    trace_time_s: float | None = None   # first TRACKING to DONE, by the stamps [s]
    pose_stamp_ns: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    #                                     (N,) header stamps of the tip poses
    reached_stamp_ns: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    reached_index: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    #                                     (R,) when each planner sample was first reached,
    #                                     by stamp, and its index; sorted by stamp
    run: dict = field(default_factory=dict)  # the run: shape, law, fidelity, start
    plan_digest: str | None = None      # of the last plan's samples: equal plans, equal digest


def tracking_errors(planned, positions, quaternions, stamps, tracking, reached_stamps,
                    reached_index, rcm_point) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tip poses' errors while tracking, (N,) each [m], NaN where they do not count:
    the tip to the segment being traced (from the sample last reached to the next, by
    the stamps), to the nearest point of the planned path, and the needle line to the
    RCM point. `stamps` (N,) of the poses (N, 3) and (N, 4) (x, y, z, w); `tracking` (N,)
    bool; the samples reached: their stamps, sorted, and indices. The tip counts for the
    path from the stamp sample 0 was reached at (before, it comes from the entry point,
    which is not on the path); the RCM error wherever the controller was tracking."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    stamps, tracking = np.asarray(stamps), np.asarray(tracking, dtype=bool)
    reached_stamps = np.asarray(reached_stamps, dtype=np.int64)
    reached_index = np.asarray(reached_index, dtype=np.int64)
    tip_error = np.full(len(positions), np.nan)
    path_distance = np.full(len(positions), np.nan)
    rcm_error = np.full(len(positions), np.nan)
    if not tracking.any():
        return tip_error, path_distance, rcm_error
    at_zero = reached_stamps[reached_index == 0]
    on_path = tracking & (stamps >= (at_zero.min() if len(at_zero)
                                     else np.iinfo(np.int64).max))
    if planned is not None and len(planned) and on_path.any():
        path_distance[on_path] = polyline_distance(positions[on_path], planned)
        k, following = traced_segments(stamps[on_path], reached_stamps,
                                       np.minimum(reached_index, len(planned) - 1),
                                       len(planned))
        tip_error[on_path] = segment_distance(positions[on_path], planned[np.maximum(k, 0)],
                                              planned[following])
    rcm_error[tracking] = line_distance(rcm_point, positions[tracking],
                                        np.asarray(quaternions)[tracking])
    return tip_error, path_distance, rcm_error


def analyse(bag, scene=None) -> Analysis:
    """Read what report() and plot() need: the plan, the statuses, the tip poses."""
    bag = as_bag(bag)
    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    present = {name for name, t in bag.topics.items() if t.count > 0}
    tip_topic = graph.SIM_TIP_POSE.name if graph.SIM_TIP_POSE.name in present else (
        graph.MEASURED_CP.name if graph.MEASURED_CP.name in present else None)
    last_path: RawMessage | None = None
    status_ns, status_stamp, status_state, events = [], [], [], []
    shape = law = fidelity = None
    pose_ns, pose_data = [], []
    plan_topic, status_topic = graph.PLANNED_PATH.name, graph.CONTROLLER_STATUS.name
    force_topic, force_ns, force_data = graph.SIM_TROCAR_FORCE.name, [], []
    sample_topic, sim_status_topic = graph.PATH_SAMPLE.name, graph.SIM_STATUS.name
    wanted = [plan_topic, status_topic, force_topic, sample_topic, sim_status_topic] + \
        ([tip_topic] if tip_topic else [])
    for raw in iter_messages(bag, wanted):
        if raw.topic == tip_topic:
            pose_ns.append(raw.log_time_ns)
            pose_data.append(raw.data)
        elif raw.topic == force_topic:
            force_ns.append(raw.log_time_ns)
            force_data.append(raw)
        elif raw.topic == status_topic:
            status = decode(raw)
            stamp = stamp_nanoseconds(status.header.stamp)
            status_ns.append(raw.log_time_ns)
            status_stamp.append(stamp)
            status_state.append(status.state)
            law = law or status.mode or None  # the message's name for the law
            if status.event == ControllerStatus.EVENT_REACHED and \
                    status.event_source == TaskDelta.SOURCE_PLANNER:
                events.append((raw.log_time_ns, status.event_index, stamp))
        elif raw.topic == sample_topic:
            shape = shape or decode(raw).shape or None
        elif raw.topic == sim_status_topic:
            if fidelity is None:
                values = {v.key: v.value for v in decode(raw).values}
                fidelity = values.get('fidelity') or None
        elif raw.topic == plan_topic and (
                last_path is None or raw.log_time_ns >= last_path.log_time_ns):
            last_path = raw

    # The figures of the path are the last plan's: its samples reached, logged after it
    # (a trace of an earlier plan is not this plan's, whatever its indices).
    plan_ns = -1 if last_path is None else last_path.log_time_ns
    reached = {}
    for log_ns, index, stamp in events:
        if log_ns >= plan_ns:
            reached[index] = min(stamp, reached.get(index, stamp))

    planned = None
    if last_path is not None:
        path = decode(last_path)
        planned = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                            for p in path.poses], dtype=np.float64).reshape(-1, 3)

    order = np.argsort(np.asarray(pose_ns, dtype=np.int64), kind='stable')
    pose_ns_array = np.asarray(pose_ns, dtype=np.int64)[order]
    positions, quaternions = pose_arrays(pose_data, bag.topics[tip_topic].type) \
        if tip_topic else (np.empty((0, 3)), np.empty((0, 4)))
    positions, quaternions = positions[order], quaternions[order]
    # Poses and statuses are matched by their header stamps (one time base, sim time in
    # lockstep), not by when the recorder happened to receive them.
    pose_stamp = header_stamps_ns(pose_data, bag.topics[tip_topic].type)[order] \
        if tip_topic else np.empty(0, dtype=np.int64)

    s_order = np.lexsort((np.asarray(status_ns, dtype=np.int64),
                          np.asarray(status_stamp, dtype=np.int64)))
    s_ns = np.asarray(status_stamp, dtype=np.int64)[s_order]
    s_state = np.asarray(status_state, dtype=np.int64)[s_order]
    s_this_plan = np.asarray(status_ns, dtype=np.int64)[s_order] >= plan_ns
    tracking = _tracking_at(s_ns, s_state, pose_stamp)

    forces = _forces(force_data)
    force_tracking = _tracking_at(s_ns, s_state, forces[1])
    trace_time_s = None
    tracking_stamps = s_ns[(s_state == ControllerStatus.TRACKING) & s_this_plan]
    done_stamps = s_ns[(s_state == ControllerStatus.DONE) & s_this_plan]
    if len(tracking_stamps) and len(done_stamps) and done_stamps[-1] >= tracking_stamps[0]:
        trace_time_s = (done_stamps[-1] - tracking_stamps[0]) * 1e-9

    by_stamp = sorted((stamp, index) for index, stamp in reached.items())
    reached_stamp = np.array([r[0] for r in by_stamp], dtype=np.int64)
    reached_index = np.array([r[1] for r in by_stamp], dtype=np.int64)
    tip_error, path_distance, rcm_error = tracking_errors(
        planned, positions, quaternions, pose_stamp, tracking, reached_stamp, reached_index,
        scene.rcm_point)

    missing = [t for t in (plan_topic, status_topic) if t not in present]
    if tip_topic is None:
        missing.append(f'{graph.SIM_TIP_POSE.name} (or {graph.MEASURED_CP.name})')
    if graph.SERVO_JP.name not in present:
        missing.append(graph.SERVO_JP.name)
    servo = bag.topics.get(graph.SERVO_JP.name)
    return Analysis(
        start_ns=bag.start_ns, end_ns=bag.end_ns, planned=planned, reached=len(reached),
        tip_topic=tip_topic, pose_ns=pose_ns_array, positions=positions,
        quaternions=quaternions, tracking=tracking, tip_error=tip_error,
        path_distance=path_distance, rcm_error=rcm_error,
        status_count=len(s_ns), servo_count=servo.count if servo else 0,
        servo_span_s=servo.span_s if servo else 0.0, missing=missing,
        force_ns=forces[0], force_stamp_ns=forces[1], force_n=forces[2],
        force_tracking=force_tracking,
        trace_time_s=trace_time_s, pose_stamp_ns=pose_stamp,
        reached_stamp_ns=reached_stamp, reached_index=reached_index,
        run={'shape': shape, 'law': law, 'fidelity': fidelity,
             'start': _utc(bag.start_ns)},
        plan_digest=plan_digest(planned))


def _utc(ns: int | None) -> str | None:
    """A log time [ns] as 'YYYY-MM-DD HH:MM UTC'."""
    if ns is None:
        return None
    return datetime.fromtimestamp(ns * 1e-9, tz=UTC).strftime('%Y-%m-%d %H:%M UTC')


def run_title(run: Analysis) -> str:
    """The run as a user names it: 'heart, rcm, realistic, 2026-12-16 15:02 UTC' (what
    the bag cannot tell is left out)."""
    return ', '.join(str(v) for v in (run.run.get('shape'), run.run.get('law'),
                                      run.run.get('fidelity'), run.run.get('start')) if v)


def path_positions(run: Analysis) -> np.ndarray:
    """How far along the planned path [m] (its arc length) each tip pose is: between
    the stamps at which two consecutive samples were reached, in proportion to the time;
    NaN before sample 0 is reached, after the last and where there is no plan. The same
    plan gives the same scale to every run, so their errors can be laid over each other."""
    out = np.full(len(run.pose_stamp_ns), np.nan)
    if run.planned is None or len(run.planned) < 2 or not len(run.reached_index):
        return out
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(run.planned, axis=0),
                                                         axis=1))])
    keep = run.reached_index < len(arc)
    stamps = run.reached_stamp_ns[keep].astype(np.float64)
    along = arc[run.reached_index[keep]]
    if not len(stamps):
        return out
    t = run.pose_stamp_ns.astype(np.float64)
    inside = (t >= stamps[0]) & (t <= stamps[-1])
    out[inside] = np.interp(t[inside], stamps, along)
    return out


def _forces(raws: list[RawMessage]):
    """(log times (F,), stamps (F,), magnitudes (F,) [N]) of trocar force messages, in
    log-time order."""
    raws = sorted(raws, key=lambda raw: raw.log_time_ns)
    magnitudes = np.empty(len(raws))
    for i, raw in enumerate(raws):
        f = decode(raw).wrench.force
        magnitudes[i] = math.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)
    log = np.array([raw.log_time_ns for raw in raws], dtype=np.int64)
    stamps = header_stamps_ns([raw.data for raw in raws], graph.SIM_TROCAR_FORCE.type) \
        if raws else np.empty(0, dtype=np.int64)
    return log, stamps, magnitudes


def _tracking_at(status_stamps: np.ndarray, status_states: np.ndarray,
                 stamps: np.ndarray) -> np.ndarray:
    """For each stamp: was the last status stamped at or before it TRACKING?"""
    if not len(status_stamps):
        return np.zeros(len(stamps), dtype=bool)
    last = np.searchsorted(status_stamps, stamps, side='right') - 1
    return (last >= 0) & (status_states[np.maximum(last, 0)] == ControllerStatus.TRACKING)


def finite_values(values: np.ndarray) -> np.ndarray:
    """The finite entries of `values` (NaN marks a pose that does not count)."""
    return values[np.isfinite(values)]


def report(bag, scene=None) -> dict:
    """The run's figures, a dict in SI units (None where the bag cannot tell): samples
    planned and reached, the tip's tracking error and path distance, the RCM error, the
    trocar force, durations and rates, drops, the plan's digest, and whether (and how
    much) the bag was recovered. Each key's definition: docs/guides/recording.md and
    docs/architecture.md, "Bags". `scene` defaults to eyerobot_kinematics.default_scene().
    """
    bag = as_bag(bag)
    return figures_of(bag, analyse(bag, scene))


def figures_of(bag: Bag, run: Analysis) -> dict:
    wall = None if run.start_ns is None else (run.end_ns - run.start_ns) * 1e-9
    sim = float(run.pose_stamp_ns.max() - run.pose_stamp_ns.min()) * 1e-9 \
        if len(run.pose_stamp_ns) else None
    dropped = (bag.recorder_metadata or {}).get('dropped_total')
    try:
        dropped = None if dropped is None else int(dropped)
    except ValueError:
        dropped = None
    traced = tracking_figures(run.planned, run.reached, run.tip_error, run.path_distance,
                              run.rcm_error, run.force_n[run.force_tracking],
                              run.trace_time_s, run.plan_digest)
    return {
        **{key: traced[key] for key in ('samples_planned', 'samples_reached',
                                        'tip_error_rms_m', 'tip_error_max_m',
                                        'path_distance_rms_m', 'path_distance_max_m',
                                        'rcm_error_max_m')},
        'wall_duration_s': wall,
        'sim_duration_s': sim,
        'real_time_factor': sim / wall if sim is not None and wall else None,
        'control_rate_wall_hz': run.servo_count / run.servo_span_s if run.servo_span_s > 0
        else None,
        'dropped_messages': dropped,
        **{key: traced[key] for key in ('trocar_force_rms_n', 'trocar_force_max_n',
                                        'trocar_force_above_share', 'trace_sim_duration_s',
                                        'plan_digest')},
        'recovered': bag.recovered,
        'lost': {'messages': bag.lost_messages, 'problems': bag.problems},
    }


def tracking_figures(planned, reached: int, tip_error, path_distance, rcm_error,
                     tracking_force_n, trace_time_s: float | None,
                     plan_digest: str | None) -> dict:
    """The figures of how well a run traced its plan, from the errors of tracking_errors
    (NaN: not counted), the trocar force's magnitudes while tracking [N] and the trace's
    sim time [s]; None where there is nothing to tell. A bag's report and an in-process
    experiment (eyerobot_bringup.experiment) give these the same way."""
    tip, rcm = finite_values(np.asarray(tip_error)), finite_values(np.asarray(rcm_error))
    path = finite_values(np.asarray(path_distance))
    force = np.asarray(tracking_force_n, dtype=np.float64)
    return {
        'samples_planned': 0 if planned is None else len(planned),
        'samples_reached': reached,
        'tip_error_rms_m': float(np.sqrt(np.mean(tip * tip))) if len(tip) else None,
        'tip_error_max_m': float(tip.max()) if len(tip) else None,
        'path_distance_rms_m': float(np.sqrt(np.mean(path * path))) if len(path) else None,
        'path_distance_max_m': float(path.max()) if len(path) else None,
        'rcm_error_max_m': float(rcm.max()) if len(rcm) else None,
        'trocar_force_rms_n': float(np.sqrt(np.mean(force * force))) if len(force) else None,
        'trocar_force_max_n': float(force.max()) if len(force) else None,
        'trocar_force_above_share': float(np.mean(force > FORCE_THRESHOLD_N))
        if len(force) else None,
        'trace_sim_duration_s': trace_time_s,
        'plan_digest': plan_digest,
    }


def plan_digest(planned) -> str | None:
    """Of a plan's samples (M, 3) [m]: equal plans, equal digest."""
    return None if planned is None else \
        hashlib.sha256(np.ascontiguousarray(planned, dtype=np.float64).tobytes()).hexdigest()[:16]
