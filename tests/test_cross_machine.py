"""The graph across machines, as users run it (docs/guides/operating.md, "Several
machines").

Two Linux network namespaces stand for two machines, joined by a veth pair with
addresses of their own (LINK_NETWORK; nothing outside the namespaces is touched):
the simulator runs in one (`eyerobot-sim`, realtime, realistic), the demo with every
other node in the other (`eyerobot-demo --realtime --without sim`). Discovery goes by
ROS_STATIC_PEERS (each side names the other's address; the range stays LOCALHOST) or by
the SUBNET range (multicast over the link). Each namespace drops 1 % of the packets
that come in over the link (nftables, `numgen random`), and every message that crosses
the link leaves 2 ms late (`link_delay_s`, eyerobot_common.faults.LinkDelay: this
machine's kernel has no netem). Both sides use the shipped Fast DDS profile for
networks (eyerobot_bringup/config/fastdds_network.xml). The heart (a sixteenth of its
size, every 8th vertex: 28 samples, to keep the run short) is traced: every sample reached in
order, the errors within the bounds below, and the link seen carrying the traffic and
losing some of it.

The test makes the namespaces as root and removes them after (their link and filters
go with them), also when it fails; without root, `ip netns` or nftables (installed with
apt-get where it is missing) it skips and says why. `pytest -s` prints the figures.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from graph_testing import (
    LAUNCH_ON_A_LOADED_MACHINE,
    bag_statuses_and_plan,
    reached_in_order,
    script,
)
from ros_testing import ChildProcess
from system_packages import installed

from eyerobot_bringup.demo import realtime_timing
from eyerobot_common import graph
from eyerobot_planner.shapes import load_shape
from eyerobot_recording import open_bag, read_messages
from eyerobot_recording.reader import header_stamps_ns, iter_messages

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
NETWORK_PROFILE = REPO / 'eyerobot_bringup' / 'config' / 'fastdds_network.xml'
# The link: a /30 of a private range, one address for each end.
LINK_NETWORK, SIM_ADDRESS, CONTROL_ADDRESS = '10.231.19.0/30', '10.231.19.1', '10.231.19.2'
LINK_DEVICE = 'veth0'  # the name of each end, inside its namespace
FILTER_TABLE = 'eyerobot_link'  # the nftables table of each namespace
LOSS_PERCENT = 1
LINK_DELAY_S = 0.002
CONTROL_PERIOD_S = 0.002
UM = 1e-6
# The bounds of the run: the end-to-end test's targets for the realistic simulator (tip
# RMS 5 um, max 15 um), the RCM as the tip (a late set-point moves the needle line as
# much as the tip), the demo's trocar force limit (7.5 mN). On the idle machine a run on
# one machine keeps 0.1 um RMS; a loaded one, late by tens of ms, jumps a few um in
# single poses (docs/guides/control.md, "Real time"); the link adds its delay and the
# late repairs of what it loses.
MAX_TIP_RMS_UM, MAX_TIP_UM, MAX_RCM_UM, MAX_FORCE_MN = 5.0, 15.0, 15.0, 7.5
DEMO_TIMEOUT_S = 450.0  # generous: a slow machine's fresh-clone CI needed over 150 s
HEART_EVERY = 8  # every 8th vertex of the heart ...
HEART_SCALE_M = 0.0015 / 16  # ... at a 16th of the scene's 1.5 mm per unit: 28 samples
RECORD_S = 10.0  # the recorder listens this long once the simulator is up [s]
# The run's identity, given to both parts (the demo gives it to its nodes, the simulator
# takes it by hand): each checks that no other run is on the domain (eyerobot_common.runs).
RUN_ID = f'cross-machine-{os.getpid()}'
  # the SUBNET check: the simulator's state recorded across the link this long


def _run(*command, check=True) -> subprocess.CompletedProcess:
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    if check and result.returncode != 0:
        raise RuntimeError(f'{" ".join(command)}: {result.stderr.strip() or result.stdout}')
    return result


class Link:
    """Two network namespaces, `sim` and `control`, joined by a veth pair; each drops
    LOSS_PERCENT of the packets that come in over the link. `remove()` takes it all
    away: a namespace's devices and nftables tables go with it."""

    SIDES = ('sim', 'control')

    def __init__(self):
        self.names = {side: f'eyerobot-{os.getpid()}-{side}' for side in self.SIDES}
        self.addresses = {'sim': SIM_ADDRESS, 'control': CONTROL_ADDRESS}

    def make(self) -> None:
        prefix = LINK_NETWORK.split('/')[1]
        for name in self.names.values():
            _run('ip', 'netns', 'add', name)
        sim, control = self.names['sim'], self.names['control']
        # Made inside the namespaces: the veth never appears in this machine's own.
        _run('ip', 'link', 'add', LINK_DEVICE, 'netns', sim, 'type', 'veth', 'peer', 'name',
             LINK_DEVICE, 'netns', control)
        for side, name in self.names.items():
            _run('ip', '-n', name, 'addr', 'add', f'{self.addresses[side]}/{prefix}', 'dev',
                 LINK_DEVICE)
            _run('ip', '-n', name, 'link', 'set', 'lo', 'up')
            _run('ip', '-n', name, 'link', 'set', LINK_DEVICE, 'up')

    def add_loss(self) -> None:
        """In each namespace: count what comes in over the link, drop LOSS_PERCENT of it."""
        rules = f'''table inet {FILTER_TABLE} {{
          chain input {{
            type filter hook input priority 0; policy accept;
            iifname "{LINK_DEVICE}" counter
            iifname "{LINK_DEVICE}" numgen random mod 100 < {LOSS_PERCENT} counter drop
          }}
        }}'''
        for name in self.names.values():
            result = subprocess.run(['ip', 'netns', 'exec', name, 'nft', '-f', '-'],
                                    input=rules, capture_output=True, text=True, timeout=60)
            if result.returncode != 0:
                raise RuntimeError(f'nft: {result.stderr.strip()}')

    def counters(self, side: str) -> tuple[int, int]:
        """(packets that came in over the link, of them dropped) in `side`."""
        listing = json.loads(_run('ip', 'netns', 'exec', self.names[side], 'nft', '-j', 'list',
                                  'table', 'inet', FILTER_TABLE).stdout)
        counts = [item['counter']['packets'] for entry in listing['nftables']
                  if 'rule' in entry for item in entry['rule']['expr'] if 'counter' in item]
        return counts[0], counts[1]

    def prefix(self, side: str) -> tuple[str, ...]:
        return ('ip', 'netns', 'exec', self.names[side])

    def remove(self) -> None:
        for name in self.names.values():
            # Anything still running in it (ours: only this test starts processes there).
            pids = _run('ip', 'netns', 'pids', name, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            _run('ip', 'netns', 'del', name, check=False)


@pytest.fixture(scope='module')
def link():
    if sys.platform != 'linux':
        pytest.skip('network namespaces are Linux only')
    if os.geteuid() != 0:
        pytest.skip('needs root: it makes two network namespaces and a veth pair')
    if shutil.which('ip') is None:
        pytest.skip('needs `ip` (iproute2) for the network namespaces')
    nft, why = installed('nftables', 'nft')
    if nft is None:
        pytest.skip(why)
    made = Link()
    try:
        made.make()
        made.add_loss()
    except RuntimeError as error:
        made.remove()  # what was made of it
        pytest.skip(f'the two namespaces could not be made: {error}')
    try:
        yield made
    finally:
        made.remove()
    assert not any(name in _run('ip', 'netns', 'list').stdout for name in made.names.values())


def _environment(link: Link, side: str, discovery: str) -> dict[str, str]:
    """What a user sets on each machine: the same ROS_DOMAIN_ID (this test run's), the
    discovery, the network profile."""
    env = {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(NETWORK_PROFILE)}
    if discovery == 'static_peers':  # each names the other; nothing else is searched
        other = 'control' if side == 'sim' else 'sim'
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   ROS_STATIC_PEERS=link.addresses[other])
    else:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        env.pop('ROS_STATIC_PEERS', None)
    return env


def _simulator(link: Link, discovery: str) -> ChildProcess:
    return ChildProcess([script('eyerobot-sim'), '--ros-args', '-p', 'timing:=realtime',
                         '-p', f'control_period_s:={CONTROL_PERIOD_S}',
                         '-p', 'ground_truth_every:=5',  # as the graph's params file
                         '-p', f'link_delay_s:={LINK_DELAY_S}', '-p', f'run_id:={RUN_ID}'],
                        env=_environment(link, 'sim', discovery), prefix=link.prefix('sim'))


def _small_heart(path: Path) -> Path:
    """The heart's every HEART_EVERY-th vertex (the planner scales it, HEART_SCALE_M)."""
    points = np.asarray(load_shape('heart').points)[::HEART_EVERY]
    path.write_text(f'# x y z [shape units]: every {HEART_EVERY}th vertex of the heart\n' + ''.join(
        f'{x!r} {y!r} {z!r}\n' for x, y, z in points.tolist()))
    return path


def _percentile_ms(values_ns, q) -> float:
    return float(np.percentile(values_ns, q)) * 1e-6


# The suite's 180 s is too short for the demo across the link on a slow machine (a
# fresh-clone CI timed out at 180 s when ten million additions took 4.2 s).
@pytest.mark.timeout(600)
def test_the_heart_is_traced_across_a_lossy_delayed_link_found_by_static_peers(link, tmp_path):
    shape, out = _small_heart(tmp_path / 'heart.txt'), tmp_path / 'run'
    before = {side: link.counters(side) for side in Link.SIDES}
    started = time.monotonic()
    sim = _simulator(link, 'static_peers')
    demo = None
    try:
        demo = ChildProcess(
            [script('eyerobot-demo'), '--realtime', '--without', 'sim', '--shape', str(shape),
             '--set', f'planner.scale_m={HEART_SCALE_M!r}',
             '--set', f'controller.link_delay_s={LINK_DELAY_S}',
             *LAUNCH_ON_A_LOADED_MACHINE, '--control-period', str(CONTROL_PERIOD_S),
             '--max-tip-error-um', str(MAX_TIP_UM), '--max-rcm-error-um', str(MAX_RCM_UM),
             '--timeout', str(DEMO_TIMEOUT_S), '--run-id', RUN_ID, '--out', str(out)],
            env=_environment(link, 'control', 'static_peers'), prefix=link.prefix('control'))
        demo.proc.wait(DEMO_TIMEOUT_S + 60)
        wall_s = time.monotonic() - started
        assert sim.proc.poll() is None, f'the simulator died:\n{sim.output()[-3000:]}'
        assert demo.proc.returncode == 0, demo.output()[-4000:] + sim.output()[-2000:]
    finally:
        if demo is not None:
            demo.__exit__(None, None, None)
        sim.__exit__(None, None, None)
    after = {side: link.counters(side) for side in Link.SIDES}

    bag = open_bag(out / 'bag')
    statuses, planned = bag_statuses_and_plan(bag)
    figures = json.loads((out / 'report.json').read_text())
    # How late the link made things: the simulator's state at the recorder after its stamp
    # (one clock: the namespaces share the machine's), each set-point after the state it
    # answers (there and back); the packets that came in over the link on each side, and
    # of them dropped.
    raws = list(iter_messages(bag, [graph.MEASURED_JS.name]))
    state_ns = np.array([r.log_time_ns for r in raws]) - header_stamps_ns(
        [r.data for r in raws], graph.MEASURED_JS.type)
    periods, setpoint_ns = realtime_timing(out / 'bag', CONTROL_PERIOD_S)
    heard = {side: (after[side][0] - before[side][0], after[side][1] - before[side][1])
             for side in Link.SIDES}
    servo_count = sum(1 for _ in iter_messages(bag, [graph.SERVO_JP.name]))
    print(f"\ncross-machine heart (static peers, {LINK_DELAY_S * 1e3:g} ms delay, "
          f"{LOSS_PERCENT} % loss): {figures['samples_reached']} / {planned} samples; tip RMS "
          f"{figures['tip_error_rms_m'] / UM:.3f} um, max {figures['tip_error_max_m'] / UM:.3f}"
          f" um, RCM max {figures['rcm_error_max_m'] / UM:.3f} um, trocar force max "
          f"{figures['trocar_force_max_n'] * 1e3:.3f} mN; traced in "
          f"{figures['trace_sim_duration_s']:.1f} s of sim time (the run "
          f"{figures['wall_duration_s']:.1f} s of wall time, the test {wall_s:.1f} s, servo_jp "
          f"{figures['control_rate_wall_hz']:.0f} per wall s); the state at "
          f"the controller's side p50 / p99 {_percentile_ms(state_ns, 50):.2f} / "
          f"{_percentile_ms(state_ns, 99):.2f} ms after its stamp, set-points p50 / p99 "
          f"{_percentile_ms(setpoint_ns, 50):.2f} / {_percentile_ms(setpoint_ns, 99):.2f} ms "
          f"after their state; the simulator's periods p50 / p99 {periods['p50_s'] * 1e3:.2f} / "
          f"{periods['p99_s'] * 1e3:.2f} ms; packets in over the link, dropped: sim side "
          f"{heard['sim'][0]}, {heard['sim'][1]}; control side {heard['control'][0]}, "
          f"{heard['control'][1]}; the controller: {statuses[-1].text}")

    # Every sample reached once and in order (the controller's status, in the bag).
    assert planned and reached_in_order(statuses) == list(range(planned))
    # The errors: the true tip (ground truth from the other machine) against the plan.
    assert figures['samples_reached'] == figures['samples_planned'] == planned
    # Every message the graph published reached the recorder (the writers' history holds
    # what a lossy link needs sent again); if not, which topics lost how many.
    assert figures['dropped_messages'] == 0, (bag.recorder_metadata or {}).get('dropped')
    assert figures['tip_error_rms_m'] <= MAX_TIP_RMS_UM * UM, figures
    assert figures['tip_error_max_m'] <= MAX_TIP_UM * UM, figures
    assert figures['rcm_error_max_m'] <= MAX_RCM_UM * UM, figures
    assert figures['trocar_force_max_n'] <= MAX_FORCE_MN * 1e-3, figures
    # The link was in the way: everything that crossed it came at least its delay late ...
    assert np.min(state_ns) >= LINK_DELAY_S * 1e9
    assert np.min(setpoint_ns) >= 2 * LINK_DELAY_S * 1e9
    # ... in packets, some of them lost: the simulator's side heard the set-points, the
    # other side the state.
    assert heard['sim'][0] >= servo_count and heard['control'][0] >= len(raws)
    assert heard['sim'][1] > 0 and heard['control'][1] > 0


def test_the_subnet_range_finds_the_other_machine_without_peers(link, tmp_path):
    """SUBNET: discovery by multicast over the link, no address given. The recorder on the
    control side records what the simulator on the other side publishes."""
    sim = _simulator(link, 'subnet')
    recorder = None
    try:
        recorder = ChildProcess([script('eyerobot-record'), '--ros-args', '-p',
                                 f'output:={tmp_path / "bag"}'],
                                env=_environment(link, 'control', 'subnet'),
                                prefix=link.prefix('control'))
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and 'simulator up' not in sim.output():
            assert sim.proc.poll() is None, sim.output()[-3000:]
            time.sleep(0.2)
        time.sleep(RECORD_S)
    finally:
        if recorder is not None:
            recorder.__exit__(None, None, None)
        sim.__exit__(None, None, None)
    counts = {}
    for topic, _, _, _message in read_messages(open_bag(tmp_path / 'bag'),
                                               [graph.MEASURED_JS.name, graph.SIM_STATUS.name]):
        counts[topic] = counts.get(topic, 0) + 1
    # A stream crossed the link, not a stray message: at least 100 states. (A second's
    # worth in 3 s was a rate, which a slow machine did not keep: 361 of 500.)
    assert counts.get(graph.MEASURED_JS.name, 0) >= 100, counts
    assert counts.get(graph.SIM_STATUS.name, 0) >= 1, counts
