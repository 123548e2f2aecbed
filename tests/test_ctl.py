"""eyerobot-ctl against a launched graph: services, status and parameters from the shell,
with exit codes 0 (done), 1 (refused, with the reason) and 2 (no answer, bad arguments)."""

import os
import queue
import signal
import subprocess
import sys
import threading
import time

import pytest
from graph_testing import FAST_IDEAL_ENTRY, LAUNCH_ON_A_LOADED_MACHINE, TRACE_TIMEOUT_S, script
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, run_or_show_stacks
from test_command_line import CLOSED_PIPE_EXIT, closed_stdout_run

from eyerobot_common.domains import claim_domain_id

pytestmark = pytest.mark.ros



def ctl(*args, env=None):
    """eyerobot-ctl with `args`: its exit code, output and errors. It is given its own
    --timeout (default 10 s) to wait for the graph, plus EXIT_TIMEOUT_S to start and end."""
    waits = float(args[1]) if args[:1] == ('--timeout',) else 10.0
    result = run_or_show_stacks([sys.executable, script('eyerobot-ctl'), *args],
                                waits + EXIT_TIMEOUT_S, env=env)
    return result.returncode, result.stdout.strip(), result.stderr.strip()


@pytest.fixture(scope='module')
def launched(tmp_path_factory):
    out = tmp_path_factory.mktemp('ctl') / 'run'
    launcher = subprocess.Popen(
        [sys.executable, script('eyerobot-launch'), '--set', 'sim.fidelity=ideal',
         *LAUNCH_ON_A_LOADED_MACHINE, *FAST_IDEAL_ENTRY,
         '--set', 'delta.source=manual', '--out', str(out)], stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        code, _, err = ctl('--timeout', str(STARTUP_TIMEOUT_S), 'status')
        assert code == 0, err
        yield
    finally:
        os.killpg(launcher.pid, signal.SIGINT)
        launcher.wait(timeout=EXIT_TIMEOUT_S)


def test_status_and_services(launched):
    code, out, _ = ctl('status')
    assert code == 0 and out.split()[0] in ('IDLE', 'HOLDING') and 'tip error' in out
    assert ctl('hold')[:2] == (0, 'hold requested')
    assert ctl('resume')[:2] == (0, 'resumed')
    code, out, _ = ctl('shape', 'no_such_shape')
    assert code == 1 and out.startswith('refused: ') and 'no_such_shape' in out
    code, out, _ = ctl('enter')
    assert code == 0 and 'entering' in out.lower()
    assert ctl('hold')[:2] == (0, 'hold requested')
    code, out, _ = ctl('enter')  # held: the reason, said once (it was 'refused: refused: ')
    assert code == 1 and out.startswith('refused: ') and 'refused: refused' not in out, out
    assert ctl('resume')[:2] == (0, 'resumed')


def test_parameters_are_listed_read_and_set(launched):
    code, out, _ = ctl('param', 'list', 'controller')
    rows = {line.split()[0]: line.split(maxsplit=3)[1:] for line in out.splitlines()[1:]}
    assert code == 0 and rows['law'][:2] == ["'rcm'", 'live'], out
    assert rows['control_period_s'][1] == 'read-only'
    assert rows['max_tip_speed_mps'][2] == 'a float in (0.0, 0.01] m/s'  # type, range, unit
    assert ctl('param', 'get', 'controller', 'law')[:2] == (0, "'rcm'")
    assert ctl('param', 'set', 'delta', 'source', 'planner')[:2] == \
        (0, "delta source = 'planner' (taken)")
    assert ctl('param', 'get', 'delta', 'source')[:2] == (0, "'planner'")
    code, out, _ = ctl('param', 'set', 'delta', 'source', 'sideways')
    assert code == 1 and "source:='sideways' refused" in out
    code, out, _ = ctl('param', 'set', 'controller', 'control_period_s', '0.001')
    assert code == 1 and out == ('refused: controller control_period_s is read-only: it takes '
                                 'a new value only when the node starts (eyerobot-launch '
                                 '--set control_period_s=VALUE)')
    assert ctl('param', 'get', 'delta', 'source')[:2] == (0, "'planner'")
    code, out, _ = ctl('param', 'get', 'controller', 'nothing')
    assert code == 1 and out == "refused: controller has no parameter 'nothing'"
    # The controller's old name of its law: refused with the new one (and the simulator's,
    # of its timing, with its own).
    renamed = "refused: controller parameter 'mode' is now 'law' (the control law): "
    assert ctl('param', 'set', 'controller', 'mode', 'jacobian')[:2] == \
        (1, renamed + 'eyerobot-ctl param set controller law jacobian')
    assert ctl('param', 'get', 'controller', 'mode')[:2] == \
        (1, renamed + 'eyerobot-ctl param get controller law')
    assert ctl('param', 'get', 'controller', 'law')[:2] == (0, "'rcm'")
    assert ctl('param', 'get', 'sim', 'mode')[:2] == \
        (1, "refused: sim parameter 'mode' is now 'timing' (lockstep or realtime, loop-wide): "
            'eyerobot-ctl param get sim timing')
    assert ctl('param', 'get', 'sim', 'timing')[:2] == (0, "'lockstep'")
    code, step_m, _ = ctl('param', 'get', 'planner', 'step_m')  # the plan's, set back below
    assert code == 0
    code, out, _ = ctl('param', 'set', 'planner', 'stepm', '1e-5')
    assert code == 1 and out == "refused: planner has no parameter 'stepm' (the closest: step_m)"
    # Numbers as numbers: 1e-5 is no text (YAML 1.1's), -1 no integer for a float.
    assert ctl('param', 'set', 'planner', 'step_m', '1e-5')[:2] == \
        (0, 'planner step_m = 1e-05 (taken)')
    assert ctl('param', 'get', 'planner', 'step_m')[:2] == (0, '1e-05')
    code, out, _ = ctl('param', 'set', 'planner', 'step_m', '-1')  # rclpy's range check
    assert code == 1 and out.startswith('refused: Parameter step_m out of range'), out
    code, out, _ = ctl('param', 'set', 'planner', 'step_m', '0')  # then the table's: (0, ...]
    assert code == 1 and 'step_m:=0.0 refused: out of range' in out, out
    code, _, err = ctl('param', 'set', 'planner', 'step_m', 'fine')
    assert code == 2 and err == ("eyerobot-ctl: planner step_m: 'fine' is not a number (step_m "
                                 'takes a float in (0.0, 0.001] m)')
    assert ctl('param', 'set', 'planner', 'step_m', step_m)[0] == 0


def test_limits_and_the_law_are_tuned_at_run_time(launched):
    code, out, _ = ctl('param', 'set', 'controller', 'max_tip_speed_mps', '5e-4')
    assert (code, out) == (0, 'controller max_tip_speed_mps = 0.0005 (taken)')
    assert ctl('param', 'get', 'controller', 'max_tip_speed_mps')[:2] == (0, '0.0005')
    # Checked with the others, as at start-up: gain * period (0.002 s) <= 1.
    code, out, _ = ctl('param', 'set', 'controller', 'jacobian_gain_per_s', '600')
    assert code == 1 and 'must be <= 1 (stability)' in out, out
    assert ctl('param', 'get', 'controller', 'jacobian_gain_per_s')[:2] == (0, '200.0')
    # At rest (the graph idles or holds between the tests): the law at once.
    assert ctl('param', 'set', 'controller', 'law', 'jacobian')[:2] == \
        (0, "controller law = 'jacobian' (taken)")
    assert ctl('param', 'set', 'controller', 'law', 'rcm')[:2] == \
        (0, "controller law = 'rcm' (taken)")
    code, out, _ = ctl('param', 'set', 'sim', 'sensor_noise_std', '[1e-9, 1e-9, 1e-9, 1e-9, '
                       '1e-9, 0]')
    assert (code, out) == (0, 'sim sensor_noise_std = [1e-09, 1e-09, 1e-09, 1e-09, 1e-09, 0.0] '
                              '(taken)')
    assert ctl('param', 'set', 'sim', 'sensor_noise_std', '[0, 0, 0, 0, 0, 0]')[0] == 0
    assert ctl('param', 'set', 'controller', 'max_tip_speed_mps', '1e-3')[0] == 0


def test_bad_arguments_and_no_graph_exit_2():
    code, _, err = ctl('param', 'get', 'arm', 'mode')
    assert code == 2 and "invalid choice: 'arm'" in err
    code, _, err = ctl('--timeout', '0', 'hold')
    assert code == 2 and '--timeout must be > 0' in err
    domain, lock = claim_domain_id()  # a domain of its own: no graph there
    try:
        code, _, err = ctl('--timeout', '1', 'hold',
                           env=dict(os.environ, ROS_DOMAIN_ID=str(domain)))
    finally:
        lock.close()
    assert code == 2 and 'no service /eyerobot/hold within 1 s' in err


def test_a_jog_while_the_delta_node_follows_the_planner_is_refused_at_once(launched):
    assert ctl('param', 'set', 'delta', 'source', 'planner')[0] == 0
    result = run_or_show_stacks([sys.executable, script('eyerobot-jog'), '--um', '--dx', '5',
                                 '--timeout', '120'], 180)
    assert result.returncode == 1, result.stderr
    assert 'refused: the delta node takes its deltas from the planner' in result.stdout
    assert 'eyerobot-ctl manual on' in result.stdout


def test_a_jog_without_a_move_is_a_usage_error():
    result = run_or_show_stacks([sys.executable, script('eyerobot-jog'), '--um'], 60)
    assert result.returncode == 2 and 'no move: give --dx, --dy or --dz' in result.stderr


def test_stop_means_nothing_moves_until_resume_and_resume_needs_a_hold(launched):
    assert ctl('param', 'set', 'delta', 'source', 'manual')[0] == 0
    code, out, _ = ctl('stop')
    assert code == 0 and out.startswith('stopped: the task is dropped'), out
    result = run_or_show_stacks([sys.executable, script('eyerobot-jog'), '--um', '--dx', '5',
                                 '--timeout', '120'], 180)
    assert result.returncode == 1 and 'stopped' in result.stdout, result.stdout
    assert ctl('resume')[:2] == (0, 'resumed')
    code, out, _ = ctl('resume')
    assert code == 1 and out.startswith('refused: nothing to resume: the controller is IDLE')
    code, out, _ = ctl('trace')
    assert code == 1 and 'refused: the delta node passes manual moves (source manual)' in \
        out and 'eyerobot-ctl manual off first' in out, out


def _until(predicate, what: str, timeout_s: float = 90.0) -> str:
    """The first status line that `predicate` takes, from one `eyerobot-ctl status --follow`
    (one process for the whole wait: a process per look spent seconds starting each)."""
    follow = subprocess.Popen([sys.executable, script('eyerobot-ctl'), '--timeout',
                               str(timeout_s), 'status', '--follow'], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
    lines = queue.Queue()

    def read() -> None:
        for line in follow.stdout:
            lines.put(line.strip())
        lines.put(None)  # it ended

    threading.Thread(target=read, daemon=True).start()
    deadline, last = time.monotonic() + timeout_s, ''
    try:
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = lines.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                break
            if predicate(line):
                return line
            last = line
    finally:
        follow.send_signal(signal.SIGINT)
        try:
            follow.wait(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            follow.kill()
            follow.wait()
    raise AssertionError(f'no status with {what} within {timeout_s} s; last: {last} '
                         f'(eyerobot-ctl status --follow exited {follow.returncode})')


def _inside_idle() -> None:
    """The needle in the eye, the controller IDLE (entered if it was not)."""
    ctl('stop')
    ctl('resume')
    if 'inside the eye' not in ctl('status')[1] and ctl('enter')[0] == 0:
        _until(lambda out: out.startswith('IDLE') and 'inside the eye' in out,
               'the entry done')


def _jog(*moves: str):
    return run_or_show_stacks([sys.executable, script('eyerobot-jog'), '--um', *moves,
                               '--timeout', '120'], 180)


def test_hold_correct_by_hand_and_resume_from_there(launched):
    """The seed's operator: trace, hold, manual moves on, a move by hand, manual moves
    off, resume: the path goes on from where the hand put the tip, to its end."""
    _inside_idle()
    assert ctl('manual', 'off')[:2] == (0, 'manual moves off: the delta node passes path '
                                           'samples, no manual moves (source planner)')
    code, out, _ = ctl('trace', '--no-wait')
    assert code == 0 and out == 'tracing the path', out
    _until(lambda out: out.startswith('TRACKING') and int(out.split()[2]) >= 3,
           'the path at sample 3')
    # A law set mid-trace waits for the next rest (the same law here: the path goes on).
    assert ctl('param', 'set', 'controller', 'law', 'rcm')[:2] == (0, (
        "controller law = 'rcm' (law 'rcm' waits for the next rest (IDLE, HOLDING, DONE "
        'or FAULT); now TRACKING)'))
    assert ctl('hold')[:2] == (0, 'hold requested')
    assert 'waits for the next rest' not in ctl('status')[1]  # taken at the hold
    result = _jog('--dy', '20')  # source planner: refused, with what to do
    assert result.returncode == 1 and 'eyerobot-ctl manual on' in result.stdout
    assert ctl('manual', 'on')[0] == 0
    result = _jog('--dy', '20')
    assert result.returncode == 0 and 'reached' in result.stdout, result.stdout
    code, out, _ = ctl('status')
    assert out.startswith('HOLDING') and 'hold requested; moved by hand [0.0, 20.0, 0.0] ' \
        'um: resume goes on with the path from here' in out, out
    code, out, _ = ctl('resume')
    assert code == 1 and 'cannot resume the path: the delta node passes manual moves' in out
    assert ctl('manual', 'off')[0] == 0
    assert ctl('resume')[:2] == (0, 'resumed')
    assert _until(lambda out: out.startswith('DONE') and 'path done' in out, 'the path done',
                  TRACE_TIMEOUT_S).endswith('path done: 305 samples reached')
    assert ctl('manual', 'on')[0] == 0  # as the module's graph was


def test_a_task_is_waited_for_with_its_progress_and_a_stop_ends_the_wait_with_1(launched):
    """(eyerobot-ctl enter returned on acceptance, 0.6-3 s, while the entry took 11 s of
    sim time; status showed a tip error of 16073.527 um to a path sample meanwhile.)"""
    _inside_idle()
    waiting = subprocess.Popen([sys.executable, script('eyerobot-ctl'), 'retract'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               stdin=subprocess.DEVNULL)
    try:
        line = _until(lambda out: out.startswith('RETRACTING'), 'the way out under way')
        error_um = float(line.split('tip error ')[1].split()[0])
        assert error_um < 100 and '; now ' in line and ' of ' in line, line  # its progress
        assert ctl('stop')[0] == 0
        out, err = waiting.communicate(timeout=EXIT_TIMEOUT_S)
    finally:
        if waiting.poll() is None:
            waiting.kill()
            waiting.wait()
    lines = out.strip().splitlines()
    assert waiting.returncode == 1, out + err
    assert lines[0].startswith('leaving the eye:') and lines[-1].startswith(
        'retract ended: HOLDING') and 'stopped' in lines[-1], lines
    ctl('resume')
    code, out, _ = ctl('retract')  # from where it stopped, to its end
    assert code == 0 and out.splitlines()[-1].startswith('IDLE') and out.endswith(
        'out of the eye: retract done'), out


def test_retract_takes_the_needle_out_along_the_trocar(launched):
    ctl('stop')
    ctl('resume')
    if 'inside the eye' not in ctl('status')[1] and ctl('enter')[0] == 0:
        _until(lambda out: out.startswith('IDLE') or 'inside the eye' in out, 'the entry done')
        ctl('stop')
        ctl('resume')
    code, out, _ = ctl('retract')
    assert code == 0 and out.startswith('leaving the eye:'), out
    assert _until(lambda out: out.startswith('IDLE'), 'IDLE').endswith(
        'out of the eye: retract done')
    code, out, _ = ctl('retract')
    assert code == 1 and out == 'refused: the needle is not in the eye: nothing to retract'


def test_status_follow_into_a_closed_pipe_ends_quietly(launched):
    # `eyerobot-ctl status --follow | head -1`, once head has gone.
    result = closed_stdout_run([script('eyerobot-ctl'), 'status', '--follow'], timeout=60)
    assert (result.returncode, result.stderr) == (CLOSED_PIPE_EXIT, '')
