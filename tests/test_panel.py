"""The web panel's server against a launched graph (`eyerobot-launch --manual --panel`),
through its WebSocket as the page uses it: the views' geometry, the state pushed many
times a second, enter and a manual move answered and done (the true tip moved by the
step), junk, floods and a page that closes mid-command change nothing; a page of another
site and a client without the run's token are refused and nothing moves; without the
graph, the state says which nodes are missing and commands say the graph is not there.
(The page itself, in a real browser: tests/test_panel_browser.py.)"""

import asyncio
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections import Counter

import aiohttp
import numpy as np
import pytest
from graph_testing import FAST_IDEAL_ENTRY, LAUNCH_ON_A_LOADED_MACHINE, TOKEN, script, with_token
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, free_port

from eyerobot_common.domains import claim_domain_id
from eyerobot_kinematics import default_scene

pytestmark = pytest.mark.ros

ENTRY_TIMEOUT_S = 90.0
SCENE = default_scene()
# Each rest pose is the measured tip within the reach tolerance (1 um) of its set-point;
# on the ideal simulator the true tip is the measured one.
TOLERANCE_UM = 2.0
# The tip at rest: this many states in a row with the same tip (in lockstep, with nothing
# to do, sim time stands still and the simulator repeats its last pose; the page gets a
# state 25 times a second). Counted, not slept: a loaded machine makes them come later.
# The tip at rest: the same in this many pushed states in a row, which at the panel's 25 a
# second span 0.48 s, more than two of the simulator's keep-alives (0.2 s), which bring the
# ground truth up to date: the graph's params file publishes it every 5 control periods only,
# so the last moving periods' truth can come with the keep-alive (5 states, 0.2 s, read a
# truth 2.4 um short of a 20 um jog in a fresh-clone CI).
REST_STATES = 12
REST_TIMEOUT_S = 30.0


@pytest.fixture(scope='module')
def panel_url(tmp_path_factory):
    port = free_port()
    out = tmp_path_factory.mktemp('panel') / 'run'
    launcher = subprocess.Popen(
        [sys.executable, script('eyerobot-launch'), '--manual', '--panel', str(port),
         '--set', 'sim.fidelity=ideal', *LAUNCH_ON_A_LOADED_MACHINE, *FAST_IDEAL_ENTRY,
         '--out', str(out)], stdout=subprocess.DEVNULL, env=with_token(),
        stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        yield f'http://127.0.0.1:{port}'
    finally:
        os.killpg(launcher.pid, signal.SIGINT)
        launcher.wait(timeout=EXIT_TIMEOUT_S)


class Page:
    """One WebSocket client, as the page is: it reads every message, keeps the last state
    and the answers by id."""

    def __init__(self, ws):
        self.ws, self.states, self.answers, self.errors = ws, [], {}, []
        self.hello = None
        self._ids = iter(range(10_000, 1 << 30))  # apart from the junk's ids
        self._reader = asyncio.create_task(self._read())

    async def _read(self):
        async for message in self.ws:
            data = json.loads(message.data)
            kind = data['type']
            if kind == 'hello':
                self.hello = data
            elif kind == 'state':
                self.states.append(data)
            elif kind == 'answer':
                self.answers[data['id']] = data
            else:
                self.errors.append(data)

    async def until(self, condition, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f'no {what} within {timeout_s} s; last state: '
                                     f'{self.states[-1] if self.states else None}')
            await asyncio.sleep(0.05)

    async def command(self, timeout_s: float = 30.0, **fields) -> dict:
        """Send a command; its answer (or, if the server refused it, its error)."""
        id_ = next(self._ids)
        await self.ws.send_json({'id': id_, **fields})

        def refused():
            return next((e for e in self.errors if e.get('id') == id_), None)
        await self.until(lambda: id_ in self.answers or refused(), timeout_s,
                         f'answer to {fields}')
        return self.answers.get(id_) or refused()

    async def rest_tip(self, after: int) -> np.ndarray:
        """The tip [mm] once REST_STATES states in a row since `after` (a count of states)
        show it in one place."""
        def at_rest() -> bool:
            tips = [s['tip'] for s in self.states[after:][-REST_STATES:]]
            return len(tips) == REST_STATES and tips[0] is not None and \
                all(t == tips[0] for t in tips)
        await self.until(at_rest, REST_TIMEOUT_S, f'the tip at rest ({REST_STATES} states '
                         'in a row in one place)')
        return np.array(self.states[-1]['tip'])

    def controller(self) -> dict:
        return (self.states[-1].get('controller') or {}) if self.states else {}

    async def close(self):
        await self.ws.close()
        self._reader.cancel()


async def _page(session, url: str, timeout_s: float = STARTUP_TIMEOUT_S) -> Page:
    """A page of the panel's own origin, with the run's token."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return Page(await session.ws_connect(f'{url}/ws?token={TOKEN}',
                                                 headers={'Origin': url}))
        except aiohttp.ClientError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.5)


def _run(coroutine):
    return asyncio.run(asyncio.wait_for(coroutine, 300))


def test_enter_and_a_manual_move_through_the_panel(panel_url):
    async def scenario():
        async with aiohttp.ClientSession() as session:
            page = await _page(session, panel_url)
            await page.until(lambda: page.hello and page.states and
                             page.states[-1]['graph']['up'], STARTUP_TIMEOUT_S, 'the graph')
            side = page.hello['views']['side']
            assert side['eye_radius_mm'] == pytest.approx(SCENE.eye_radius * 1e3)
            # Pushed, not asked for (25 a second: the rate is printed, a loaded machine
            # makes it lower; that they come is the property).
            count, since = len(page.states), time.monotonic()
            await page.until(lambda: len(page.states) - count >= 10, STARTUP_TIMEOUT_S,
                             '10 states pushed without asking')
            print(f'10 states pushed in {time.monotonic() - since:.2f} s')
            answer = await page.command(op='enter')
            assert answer['ok'] and answer['text'].startswith('entering:'), answer
            await page.until(lambda: 'entry done' in page.controller().get('text', ''),
                             ENTRY_TIMEOUT_S, 'the entry done')
            before = await page.rest_tip(len(page.states) - 1)
            answer = await page.command(op='jog', dy_um=20)  # base y: across the plane
            assert answer['ok'] and answer['text'].startswith('reached'), answer
            moved_um = (await page.rest_tip(len(page.states)) - before) * 1e3
            expected_um = SCENE.base_to_plane(SCENE.shape_centre + [0, 20e-6, 0]) * 1e6
            np.testing.assert_allclose(moved_um, expected_um, atol=TOLERANCE_UM)
            assert page.states[-1]['plan'] if 'plan' in page.states[-1] else \
                any('plan' in s for s in page.states)  # the plan came once
            refused = await page.command(op='resume')
            assert not refused['ok'] and 'nothing to resume' in refused['text']
            # A page that comes late gets the trace so far (the jog in the eye, not the way
            # in) and the plots' last window with its first state.
            late = await _page(session, panel_url)
            await late.until(lambda: late.states, STARTUP_TIMEOUT_S, 'a first state')
            first = late.states[0]
            assert len(first['trace']) >= 5 and first['series']['t'], first
            assert all(np.hypot(*p) < SCENE.eye_radius * 1e3 for p in first['trace'])
            await late.close()
            await page.close()
    _run(scenario())


def test_manual_moves_switch_from_the_page_and_a_trace_in_manual_mode_is_refused(panel_url):
    """One rule for every client: the panel's trace while the delta node passes manual
    moves is refused with the reason (it sat at TRACKING index 0 for ever)."""
    async def scenario():
        async with aiohttp.ClientSession() as session:
            page = await _page(session, panel_url)
            await page.until(lambda: page.states and page.states[-1]['delta_source'] ==
                             'manual' and page.controller(), STARTUP_TIMEOUT_S,
                             'the delta source (--manual: manual)')
            state = page.controller()['state']
            answer = await page.command(op='trace')
            assert not answer['ok'] and 'the delta node passes manual moves (source ' \
                'manual)' in answer['text'] and 'manual off first' in answer['text'], answer
            assert page.controller()['state'] == state
            answer = await page.command(op='manual', on=False)
            assert answer['ok'] and answer['text'].startswith('manual moves off'), answer
            await page.until(lambda: page.states[-1]['delta_source'] == 'planner', 10.0,
                             'the source planner')
            answer = await page.command(op='jog', dx_um=5)
            assert not answer['ok'] and 'switch manual moves on' in answer['text'], answer
            answer = await page.command(op='manual', on=True)
            assert answer['ok'] and answer['text'].startswith('manual moves on'), answer
            await page.until(lambda: page.states[-1]['delta_source'] == 'manual', 10.0,
                             'the source manual again')
            await page.close()
    _run(scenario())


def test_junk_floods_and_a_closed_page_change_nothing(panel_url):
    async def scenario():
        async with aiohttp.ClientSession() as session:
            page = await _page(session, panel_url)
            await page.until(lambda: page.states and page.states[-1]['tip'],
                             STARTUP_TIMEOUT_S, 'the tip')
            before = page.states[-1]['tip']
            junk = ['junk', '[]', '{"id": 1}', '{"id": 2, "op": "fly"}',
                    '{"id": 3, "op": "jog", "dx_um": 1e9}', '{"id": 4, "op": "jog"}',
                    '{"id": 5, "op": "shape", "name": "../../etc/passwd"}']
            for text in junk:
                await page.ws.send_str(text)
            await page.ws.send_bytes(b'\x00\xff')
            await page.until(lambda: len(page.errors) >= len(junk) + 1, STARTUP_TIMEOUT_S,
                             'the errors')
            # Each refused, by its id where it has one (answered as they are done).
            assert Counter(e['id'] for e in page.errors) == Counter([None, None, 1, 2, 3, 4,
                                                                      5, None])
            # A flood: more than 20 commands in a second (the junk's second over); the rest
            # are refused at once.
            await asyncio.sleep(1.1)  # at least: the junk is out of the one-second window
            flood, errors_before = range(100, 140), len(page.errors)
            sent = time.monotonic()
            for k in flood:
                await page.ws.send_json({'id': k, 'op': 'hold'})

            def answered() -> int:
                return sum(k in page.answers for k in flood)
            # A refusal for the rate comes before the command is read: without its id.
            await page.until(lambda: answered() + len(page.errors) - errors_before
                             >= len(flood), 30.0, 'an answer or a refusal to each of the flood')
            span_s = time.monotonic() - sent
            refused = page.errors[errors_before:]
            assert all('commands a second' in e['text'] for e in refused), refused
            # The server counts each command between its sending and its answer, so within
            # span_s: at most 20 pass in any second of it (20 of the 40 when the flood
            # takes less than a second, as on an idle machine: 20 refused).
            assert answered() <= 20 * (math.floor(span_s) + 1), (answered(), span_s)
            await asyncio.sleep(1.1)  # at least: the flood's second over
            resumed = await page.command(op='resume')
            assert resumed.get('ok'), resumed
            # A page that closes while its move is pending: the move is done or dropped (the
            # page's pending commands are cancelled with it), never half; the graph goes on,
            # the next page is served.
            await page.ws.send_json({'id': 999, 'op': 'jog', 'dy_um': 5})
            await page.close()
            other = await _page(session, panel_url)
            await other.until(lambda: other.states and other.states[-1]['graph']['up'], 10.0,
                              'a state for the next page')
            # Done or dropped: either way, then at rest (a move half done is never at rest:
            # in lockstep sim time goes on until the move is over).
            moved_um = (await other.rest_tip(0) - before) * 1e3
            expected_um = SCENE.base_to_plane(SCENE.shape_centre + [0, 5e-6, 0]) * 1e6
            assert np.allclose(moved_um, expected_um, atol=TOLERANCE_UM) or \
                np.allclose(moved_um, 0, atol=TOLERANCE_UM), moved_um
            assert other.controller()['state'] == 'IDLE'
            assert (await other.command(op='jog', dy_um=5))['ok']
            await other.close()
    _run(scenario())


def test_a_page_of_another_site_and_a_client_without_the_token_move_nothing(panel_url):
    """Cross-site WebSocket hijacking and a local client that does not know the token:
    each refused at the handshake with 403, an HTTP request of another site too; the
    robot stays where it is and the controller in its state."""
    port = panel_url.rsplit(':', 1)[1]
    refused = [
        ('a page of another site', f'/ws?token={TOKEN}', {'Origin': 'http://evil.example'}),
        ('another port of this machine', f'/ws?token={TOKEN}',
         {'Origin': f'http://127.0.0.1:{int(port) + 1}'}),
        ('a rebound DNS name', f'/ws?token={TOKEN}',
         {'Host': f'evil.example:{port}', 'Origin': f'http://evil.example:{port}'}),
        ('no token', '/ws', {}),
        ('no token, the own origin', '/ws', {'Origin': panel_url}),
        ('a wrong token', f'/ws?token={TOKEN[:-1]}x', {}),
        ('a wrong token in the header', '/ws', {'Authorization': 'token not-the-token-at-all'})]

    async def scenario():
        async with aiohttp.ClientSession() as session:
            page = await _page(session, panel_url)
            await page.until(lambda: page.states and page.states[-1]['tip'] and
                             page.controller(), STARTUP_TIMEOUT_S, 'the tip and the state')
            before = await page.rest_tip(len(page.states) - 1)
            state = page.controller()['state']
            for what, path, headers in refused:
                with pytest.raises(aiohttp.WSServerHandshakeError) as refusal:
                    async with session.ws_connect(f'{panel_url}{path}', headers=headers) as ws:
                        await ws.send_json({'id': 1, 'op': 'enter'})
                assert refusal.value.status == 403, what
            async with session.post(f'{panel_url}/ws', data='{"id": 1, "op": "enter"}',
                                    headers={'Origin': 'http://evil.example'}) as response:
                assert response.status == 403
                assert 'origin http://evil.example is not the panel\'s own' in \
                    await response.text()
            # Nothing moved: the tip at rest where it was, the controller as it was (a
            # refused enter would have started the entry).
            await asyncio.sleep(1.0)
            np.testing.assert_allclose(await page.rest_tip(len(page.states) - 1), before,
                                       atol=1e-6)
            assert page.controller()['state'] == state
            # The same client with the token, through the header: let in.
            async with session.ws_connect(f'{panel_url}/ws', headers={
                    'Authorization': f'token {TOKEN}'}) as ws:
                assert (await ws.receive_json())['type'] == 'hello'
            await page.close()
    _run(scenario())


def test_without_the_graph_the_panel_says_what_is_missing():
    port = free_port()
    domain, lock = claim_domain_id()  # a domain of its own: no graph there
    panel = subprocess.Popen([sys.executable, script('eyerobot-panel'), '--ros-args', '-p',
                              f'port:={port}'], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                             env=with_token(dict(os.environ, ROS_DOMAIN_ID=str(domain))))

    async def scenario():
        async with aiohttp.ClientSession() as session:
            page = await _page(session, f'http://127.0.0.1:{port}')
            await page.until(lambda: page.states, STARTUP_TIMEOUT_S, 'a state')
            graph = page.states[-1]['graph']
            assert graph == {'up': False, 'missing': ['sim', 'planner', 'delta', 'controller'],
                             'status_age_s': None}
            assert page.states[-1]['controller'] is None
            answer = await page.command(op='enter')
            assert not answer['ok'] and 'enter_eye: not there' in answer['text']
            answer = await page.command(op='jog', dz_um=5)
            assert not answer['ok'] and 'the delta node: not there' in answer['text']
            async with session.get(f'http://127.0.0.1:{port}/nothing') as response:
                assert response.status == 404
            await page.close()
    try:
        _run(scenario())
    finally:
        panel.send_signal(signal.SIGINT)
        panel.wait(timeout=EXIT_TIMEOUT_S)
        lock.close()
    assert panel.returncode == 0


@pytest.mark.parametrize('token, host, origins, words', [
    ('', '0.0.0.0', '', 'the panel on 0.0.0.0: an address other than loopback needs a token'),
    ('short', '127.0.0.1', '', 'EYEROBOT_TOKEN: 5 characters; a token needs at least 16'),
    (TOKEN, '127.0.0.1', 'https://proxy.example:8443 proxy.example',
     "allowed_origins: 'proxy.example' is no origin")])
def test_a_panel_that_would_let_others_in_does_not_start(token, host, origins, words):
    origins = ['-p', f'allowed_origins:={origins}'] if origins else []
    done = subprocess.run([sys.executable, script('eyerobot-panel'), '--ros-args', '-p',
                           f'host:={host}', '-p', f'port:={free_port()}', *origins],
                          capture_output=True, text=True, timeout=STARTUP_TIMEOUT_S,
                          env=with_token(token=token), stdin=subprocess.DEVNULL)
    assert done.returncode == 2, done
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'eyerobot-panel: {words}'), done.stderr
