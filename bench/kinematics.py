"""Benchmark: eyerobot_kinematics against PyBullet's inverse kinematics.

Prints time per call (one pose) and per pose (a batch of 10,000) of FK, IK, the
Jacobian and RCM IK, then IK side by side with PyBullet's
calculateInverseKinematics on the same robot (the URDF generated from the same
model), with the position error of each, and the ratios to the targets:
one IK call at least 5x faster than PyBullet's, a batch at least 100x faster
per pose, and errors at or below 1e-12 m.

    .venv/bin/python bench/kinematics.py [--batch 10000] [--pybullet-poses 2000]

Times are the best of several repeats (the machines are shared and noisy).
"""

import argparse
import os
import tempfile
import time

import numpy as np

from eyerobot_kinematics import (
    actuators_to_joints,
    default_model,
    forward,
    inverse,
    jacobian,
    rcm_error,
    rcm_inverse,
)
from eyerobot_kinematics.transforms import quaternion_from_rotation
from eyerobot_sim.bullet import pybullet
from eyerobot_sim.urdf import MOVING_LINKS, TIP_LINK, robot_urdf

REPEATS = 5
SINGLE_CALLS = 2000
RCM_BEHIND_TIP_M = 0.01
TARGET_SINGLE_SPEEDUP = 5.0
TARGET_BATCH_SPEEDUP = 100.0
TARGET_ERROR_M = 1e-12


def best_time(function, calls: int) -> float:
    """Best over REPEATS of the mean time of one call of `function` [s]."""
    best = float('inf')
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def random_joints(count: int, rng: np.random.Generator) -> np.ndarray:
    m = default_model()
    return actuators_to_joints(rng.uniform(m.actuator_lower, m.actuator_upper, (count, 6)))


def load_robot_in_pybullet(client: int) -> tuple[int, int]:
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as file:
        file.write(robot_urdf())
    try:
        body = pybullet.loadURDF(file.name, useFixedBase=True, physicsClientId=client,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
    finally:
        os.unlink(file.name)
    names = [pybullet.getJointInfo(body, i, physicsClientId=client)[12].decode()
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))]
    assert names[:6] == list(MOVING_LINKS), names
    return body, names.index(TIP_LINK)


def pybullet_ik(client, body, tip_link, T, iterations, threshold):
    position = T[:3, 3].tolist()
    orientation = quaternion_from_rotation(T[:3, :3]).tolist()
    return pybullet.calculateInverseKinematics(
        body, tip_link, position, orientation, currentPositions=[0.0] * 6,
        maxNumIterations=iterations, residualThreshold=threshold, physicsClientId=client)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--batch', type=int, default=10_000)
    parser.add_argument('--pybullet-poses', type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(2026)

    q_batch = random_joints(args.batch, rng)
    T_batch = forward(q_batch)
    tips = T_batch[:, :3, 3]
    rcm_points = tips - RCM_BEHIND_TIP_M * T_batch[:, :3, 2]
    q1, T1, tip1, rcm1 = q_batch[0], T_batch[0], tips[0], rcm_points[0]

    rows = []
    for name, single, batch in [
        ('forward', lambda: forward(q1), lambda: forward(q_batch)),
        ('inverse', lambda: inverse(T1), lambda: inverse(T_batch)),
        ('jacobian', lambda: jacobian(q1), lambda: jacobian(q_batch)),
        ('rcm_inverse', lambda: rcm_inverse(tip1, rcm1), lambda: rcm_inverse(tips, rcm_points)),
    ]:
        per_call = best_time(single, SINGLE_CALLS)
        per_pose = best_time(batch, 1) / args.batch
        rows.append((name, per_call, per_pose))

    ik_error = np.abs(forward(inverse(T_batch))[:, :3, 3] - tips).max()
    q_rcm = rcm_inverse(tips, rcm_points, roll=q_batch[:, 5])
    rcm_tip_error = np.abs(forward(q_rcm)[:, :3, 3] - tips).max()
    rcm_line_error = rcm_error(q_rcm, rcm_points).max()

    client = pybullet.connect(pybullet.DIRECT)
    body, tip_link = load_robot_in_pybullet(client)
    count = min(args.pybullet_poses, args.batch)
    pybullet_rows = []
    for label, iterations, threshold in [('defaults: 20 iterations, 1e-4', 20, 1e-4),
                                         ('tight: 1000 iterations, 1e-12', 1000, 1e-12)]:
        start = time.perf_counter()
        solutions = np.array([pybullet_ik(client, body, tip_link, T_batch[i], iterations,
                                          threshold) for i in range(count)])
        per_pose = (time.perf_counter() - start) / count
        errors = np.linalg.norm(forward(solutions)[:, :3, 3] - tips[:count], axis=1)
        pybullet_rows.append((label, per_pose, float(np.median(errors)), float(errors.max())))
    pybullet.disconnect(client)

    print(f'eyerobot_kinematics, best of {REPEATS} repeats; batch of {args.batch} poses\n')
    print(f"{'function':<14}{'one call [us]':>16}{'batch, per pose [us]':>24}")
    for name, per_call, per_pose in rows:
        print(f'{name:<14}{per_call * 1e6:>16.2f}{per_pose * 1e6:>24.3f}')
    print(f'\nerrors over the batch: inverse {ik_error:.2e} m; rcm_inverse tip {rcm_tip_error:.2e}'
          f' m, RCM line {rcm_line_error:.2e} m  (target <= {TARGET_ERROR_M:.0e} m)')

    print(f'\nPyBullet calculateInverseKinematics, {count} poses, one call each:')
    print(f"{'settings':<32}{'per pose [us]':>15}{'median error [m]':>18}{'max error [m]':>15}")
    for label, per_pose, median, worst in pybullet_rows:
        print(f'{label:<32}{per_pose * 1e6:>15.1f}{median:>18.2e}{worst:>15.2e}')

    ours_single, ours_batch = rows[1][1], rows[1][2]
    pb_default = pybullet_rows[0][1]
    single_ratio, batch_ratio = pb_default / ours_single, pb_default / ours_batch
    print('\nratios (PyBullet with its defaults / eyerobot inverse):')
    print(f'  one call:  {single_ratio:8.1f}x   target >= {TARGET_SINGLE_SPEEDUP:.0f}x   '
          f"{'met' if single_ratio >= TARGET_SINGLE_SPEEDUP else 'NOT MET'}")
    print(f'  per pose in a batch: {batch_ratio:8.1f}x   target >= {TARGET_BATCH_SPEEDUP:.0f}x   '
          f"{'met' if batch_ratio >= TARGET_BATCH_SPEEDUP else 'NOT MET'}")
    worst = max(ik_error, rcm_tip_error, rcm_line_error)
    print(f"  error: {worst:.2e} m   target <= {TARGET_ERROR_M:.0e} m   "
          f"{'met' if worst <= TARGET_ERROR_M else 'NOT MET'}")


if __name__ == '__main__':
    main()
