"""Benchmark: how fast the controller holds after the measured state stops (wall clock).

Starts the sim (lockstep), planner, delta and controller nodes (the controller with its
shipped state_timeout_s, 0.5 s, unless --state-timeout-s), enters the eye and traces
the heart; then, per trial, once a few samples more are reached, it freezes the
simulator (SIGSTOP: no state, no keep-alive comes any more, as if it had died) and
watches controller/status until HOLDING. Per trial it takes:

- the hold's latency: from the freeze to the HOLDING status here [s], which is what an
  operator sees (it includes the transport and this process's own wake-up);
- the state's age the controller reports in that status ("measured state is 0.537 s
  old"): its own time from the last state to the hold [s].

Then it lets the simulator go on (SIGCONT), waits for the controller to say the state
is back where it was left (the hold latches), resumes it and waits for TRACKING again
(also timed: from the SIGCONT to TRACKING). Printed: median, p99 and max of each over
the trials, the design bound (state_timeout_s plus one period of the controller's
wall-clock watch, STATUS_PERIOD_S: the age is checked that often) as the target, and
the ratio to it. Printed, never asserted: tests check the hold as a property (the age
it reports is beyond the timeout) and within a bound of several times the timeout.

    .venv/bin/python bench/safety.py [--trials 20] [--state-timeout-s 0.5]
                                     [--fidelity realistic] [--samples-between 3]
"""

import argparse
import math
import os
import re
import signal
import sys
import time

from _processes import call_service, claim_domain, require_venv, script, start, stop

PROGRAM = 'bench/safety.py'
NODES = ('eyerobot-sim', 'eyerobot-planner', 'eyerobot-delta', 'eyerobot-controller')
COME_UP_S = 60.0
WAIT_S = 60.0   # the longest any one step of a trial may take before the run gives up [s]
ENTRY_S = 600.0  # the same for the entry, before the first trial [s]
AGE = re.compile(r'measured state is ([0-9.]+) s old')


def trials(n: int, state_timeout_s: float, fidelity: str, samples_between: int) -> dict:
    """`n` freezes of the simulator; per trial: hold latency [s], reported age [s], time
    from the SIGCONT back to TRACKING [s]."""
    import rclpy
    from std_srvs.srv import Trigger

    from eyerobot_common import graph
    from eyerobot_common.status import state_name
    from eyerobot_msgs.msg import ControllerStatus, TaskDelta
    from eyerobot_msgs.srv import EnterEye

    arguments = {
        'eyerobot-sim': ['-p', 'timing:=lockstep', '-p', f'fidelity:={fidelity}'],
        # The heart ten times (2,050 samples): the trials never run out of path.
        'eyerobot-planner': ['-p', 'shape:=heart', '-p', 'loops:=10',
                             '-p', 'scale_m:=0.0004'],
        # The hold latches (the shipped default): the operator's resume ends each trial.
        'eyerobot-controller': ['-p', f'state_timeout_s:={state_timeout_s}',
                                '-p', 'resume_on_fresh_state:=false'],
    }
    rclpy.init()
    node = rclpy.create_node('bench_safety')
    seen = {'state': None, 'text': '', 'reached': 0, 'hold_at': None, 'hold_text': '',
            'back_text': False, 'tracking_at': None}

    def on_status(status: ControllerStatus) -> None:
        now = time.monotonic()
        if status.event == ControllerStatus.EVENT_REACHED and \
                status.event_source == TaskDelta.SOURCE_PLANNER:
            seen['reached'] += status.event_index != seen.get('last_index')
            seen['last_index'] = status.event_index
        if status.state == ControllerStatus.HOLDING and seen['hold_at'] is None:
            seen['hold_at'], seen['hold_text'] = now, status.text
        if status.state == ControllerStatus.TRACKING and seen['tracking_at'] is None:
            seen['tracking_at'] = now
        if 'back where it was left' in status.text:
            seen['back_text'] = True
        seen['state'], seen['text'] = status.state, status.text
        seen['ready'] = math.isfinite(status.tip_error)  # it has the measured state

    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, on_status,
                             graph.qos(graph.CONTROLLER_STATUS, 100))
    children = {}

    def spin_until(condition, what: str, timeout_s: float = WAIT_S, meanwhile=None) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if meanwhile is not None:
                meanwhile()
            if time.monotonic() > deadline:
                raise RuntimeError(f'{what}: not within {timeout_s:.0f} s (the controller: '
                                   f"{state_name(seen['state']) if seen['state'] else '-'}: "
                                   f"{seen['text']})")
            if dead := [n for n, c in children.items() if c.poll() is not None]:
                raise RuntimeError(f"{', '.join(dead)} ended early")
            rclpy.spin_once(node, timeout_sec=0.02)

    results = {'latency': [], 'age': [], 'back': [], 'spurious': 0}

    def resume_a_spurious_hold() -> None:
        # Between trials: the loaded machine stalled the loop longer than state_timeout_s,
        # and the latched hold waits for the operator. Counted, and resumed.
        if seen['state'] == ControllerStatus.HOLDING and seen['back_text']:
            results['spurious'] += 1
            seen['back_text'] = False
            print(f"  a hold between trials (no freeze): {seen['text']}", file=sys.stderr,
                  flush=True)
            call_service(node, resume, Trigger.Request(), 'resume')
    sim = None
    try:
        for name in NODES:
            children[name] = start([sys.executable, script(name), '--ros-args',
                                    *arguments.get(name, [])])
        sim = children['eyerobot-sim']
        enter = node.create_client(EnterEye, graph.ENTER_EYE.name)
        resume = node.create_client(Trigger, graph.RESUME.name)
        spin_until(lambda: enter.service_is_ready() and resume.service_is_ready() and
                   seen.get('ready', False), 'the nodes up', COME_UP_S)
        answer = call_service(node, enter, EnterEye.Request(), 'enter_eye')
        if not answer.accepted:
            raise RuntimeError(f'enter_eye: {answer.message}')
        for k in range(1, n + 1):
            goal = seen['reached'] + samples_between
            seen['back_text'] = False
            spin_until(lambda goal=goal: seen['reached'] >= goal and
                       seen['state'] == ControllerStatus.TRACKING, f'trial {k}: tracking',
                       ENTRY_S if k == 1 else WAIT_S, resume_a_spurious_hold)
            seen['hold_at'] = None
            os.kill(sim.pid, signal.SIGSTOP)
            frozen_at = time.monotonic()
            spin_until(lambda: seen['hold_at'] is not None, f'trial {k}: the hold')
            latency = seen['hold_at'] - frozen_at
            age = AGE.search(seen['hold_text'])
            if age is None:
                raise RuntimeError(f"trial {k}: held for another reason: {seen['hold_text']}")
            seen['back_text'], seen['tracking_at'] = False, None
            os.kill(sim.pid, signal.SIGCONT)
            continued_at = time.monotonic()
            spin_until(lambda: seen['back_text'], f'trial {k}: the state back')
            answer = call_service(node, resume, Trigger.Request(), 'resume')
            if not answer.success:
                raise RuntimeError(f'trial {k}: resume refused: {answer.message}')
            spin_until(lambda: seen['tracking_at'] is not None, f'trial {k}: tracking again')
            results['latency'].append(latency)
            results['age'].append(float(age.group(1)))
            results['back'].append(seen['tracking_at'] - continued_at)
            print(f'  trial {k} of {n}: held {latency:.3f} s after the freeze (the state '
                  f'{age.group(1)} s old); tracking again {results["back"][-1]:.3f} s after '
                  'the state came back', file=sys.stderr, flush=True)
    finally:
        if sim is not None and sim.poll() is None:
            os.kill(sim.pid, signal.SIGCONT)  # a stopped process ends on no SIGINT
        stop(list(children.values()))
        node.destroy_node()
        rclpy.try_shutdown()
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=20,
                        help='freezes of the simulator (default 20)')
    parser.add_argument('--state-timeout-s', type=float, default=None,
                        help="the controller's state_timeout_s [s] (default: its shipped "
                             'value, 0.5 s)')
    parser.add_argument('--fidelity', default='realistic',
                        help="the simulator's fidelity (default realistic, the demo's)")
    parser.add_argument('--samples-between', type=int, default=3,
                        help='samples reached between two trials (default 3)')
    args = parser.parse_args()
    if args.trials < 1:
        parser.error('--trials must be >= 1')
    require_venv(PROGRAM, NODES)
    import numpy as np

    from eyerobot_control.control import ControllerConfig
    from eyerobot_control.controller_node import STATUS_PERIOD_S
    timeout = ControllerConfig().state_timeout_s if args.state_timeout_s is None \
        else args.state_timeout_s
    _lock = claim_domain()  # held while the run lasts
    started = time.monotonic()
    results = trials(args.trials, timeout, args.fidelity, args.samples_between)
    bound = timeout + STATUS_PERIOD_S
    width = 62
    print(f'{args.trials} freezes of the simulator ({args.fidelity}, lockstep), '
          f'state_timeout_s {timeout:g} s, the watch every {STATUS_PERIOD_S:g} s; '
          f'{time.monotonic() - started:.0f} s in all')
    print(f"{'figure':<{width}}{'median':>9}{'p99':>9}{'max':>9}{'target':>9}{'ratio':>8}")
    for key, label, target in (
            ('latency', 'hold after the freeze, seen here [s]', bound),
            ('age', "the state's age at the hold, the controller's [s]", bound),
            ('back', 'tracking again after the state came back and resume [s]', None)):
        values = np.array(results[key])
        p99 = float(np.percentile(values, 99))
        row = f'{label:<{width}}{np.median(values):>9.3f}{p99:>9.3f}{values.max():>9.3f}'
        if target is not None:
            row += f'{target:>9.3f}{values.max() / target:>7.2f}x'
        print(row)
    print(f'(target: state_timeout_s + one watch period = {bound:g} s; the ratio is the max\'s; '
          f'every hold said the state was older than {timeout:g} s: '
          f"{'yes' if min(results['age']) > timeout else 'NO'}; holds between trials, without "
          f"a freeze (the loop stalled by the machine): {results['spurious']})")


if __name__ == '__main__':
    main()
