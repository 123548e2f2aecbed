"""The web panel's page in a real browser: headless Chromium, driven over its DevTools
protocol (tests/browser.py), clicks and keys as a user's, against a launched graph
(`eyerobot-launch --manual --panel PORT`, the ideal simulator).

The page loads nothing but the server's own files and WebSocket, throws nothing, says in
a banner which nodes are missing and when the server is gone, and connects again by
itself; "enter" then "+x" at 10 um (a click) and "+y" at 5 um (the keys 2 and i) are
answered "reached" on the page and move the true tip (the simulator's ground truth,
sim/tip_pose) by what was asked; the page stacks its views on a phone and puts them side
by side on a desktop, and a screenshot of each is left (pytest's tmp dir, and
$EYEROBOT_SCREENSHOTS when set).

One graph and one browser serve the module; the test without a graph runs while the
graph starts. Chromium comes from Debian's `chromium` package, installed by the fixture
with apt-get when missing (skipped, saying why, only where it cannot be).
"""

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from collections import deque
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest
import rclpy
from browser import Browser, find_chromium, png_size
from geometry_msgs.msg import PoseStamped
from graph_testing import FAST_IDEAL_ENTRY, LAUNCH_ON_A_LOADED_MACHINE, TOKEN, script, with_token
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, free_port

from eyerobot_common import access, graph
from eyerobot_common.domains import claim_domain_id
from eyerobot_common.messages import stamp_seconds
from eyerobot_planner import shapes

pytestmark = [pytest.mark.ros,
              # apt-get install chromium (when missing) counts in the first test's set-up
              pytest.mark.timeout(600)]

UM = 1e-6
ENTRY_TIMEOUT_S = 90.0
ANSWER_TIMEOUT_S = 30.0
# Each rest pose is the measured tip within the reach tolerance (1 um) of its set-point,
# and the set-points differ by exactly the move; on the ideal simulator the true tip is
# the measured one (as tests/test_manual_control.py).
TOLERANCE_UM = 2.0
DESKTOP = (1280, 800)
PHONE = (375, 667)          # CSS pixels, at a device pixel ratio of 2
MIN_PNG_BYTES = 5000        # a blank page's PNG is smaller
NEEDED_NODES = 'sim, planner, delta, controller'  # what a panel without a graph misses


def text_of(element_id: str) -> str:
    """JavaScript: the text of the page's element (the empty text if there is none)."""
    return f'(document.getElementById("{element_id}")?.textContent ?? "")'


BANNERS = '(document.getElementById("banners").innerText || "")'


@pytest.fixture(scope='module')
def chromium():
    path, why = find_chromium()
    if path is None:
        pytest.skip(f'no Chromium for the browser test: {why}')
    return path


class Tips:
    """The true tip (sim/tip_pose) as it comes: the last few (stamp [s], position [m])."""

    def __init__(self, node):
        self.node = node
        self.poses = deque(maxlen=50)
        node.create_subscription(PoseStamped, graph.SIM_TIP_POSE.name, self._on_pose,
                                 graph.qos(graph.SIM_TIP_POSE, 100))

    def _on_pose(self, message: PoseStamped) -> None:
        p = message.pose.position
        self.poses.append((stamp_seconds(message.header.stamp), np.array([p.x, p.y, p.z])))

    def spin(self, seconds: float = 0.02) -> None:
        rclpy.spin_once(self.node, timeout_sec=seconds)

    def latest_stamp(self) -> float:
        return self.poses[-1][0] if self.poses else -math.inf

    def at_rest(self, after: float, timeout_s: float = 20.0) -> tuple[float, np.ndarray]:
        """The tip at rest at a sim time later than `after`: two poses in a row with one
        stamp (with nothing to do, sim time stands still and the simulator's keep-alive
        repeats the last pose)."""
        deadline = time.monotonic() + timeout_s
        while True:
            if len(self.poses) >= 2:
                (s0, _), (s1, p1) = self.poses[-2], self.poses[-1]
                if s0 == s1 > after:
                    return s1, p1
            assert time.monotonic() < deadline, f'the tip not at rest after {after} s ' \
                f'within {timeout_s} s'
            self.spin(0.05)


class Graph:
    """The launcher (started at once, waited for by `ready()`) and a node watching it.
    The run's token is the launcher's own (a new one): the page is opened through the
    address the launcher prints, as a user opens it."""

    def __init__(self, out: Path):
        self.port = free_port()
        self.url = None  # as the launcher prints it, with the token
        self.log = open(out.parent / 'launch.log', 'w+', encoding='utf-8')  # noqa: SIM115
        env = {k: v for k, v in os.environ.items() if k != access.TOKEN_ENV}
        self.launcher = subprocess.Popen(
            [sys.executable, script('eyerobot-launch'), '--manual', '--panel', str(self.port),
             '--set', 'sim.fidelity=ideal', *LAUNCH_ON_A_LOADED_MACHINE, *FAST_IDEAL_ENTRY,
             '--out', str(out)], stdout=self.log, env=env,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        rclpy.init()
        self.node = rclpy.create_node('panel_browser_test')
        self.tips = Tips(self.node)
        self._ready = False

    def ready(self) -> str:
        """The panel's address as the launcher printed it, once its server answers."""
        if not self._ready:
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            while (found := re.search(r'^\[launch\] the web panel: (\S+)$', self.output(),
                                      re.MULTILINE)) is None:
                assert self.launcher.poll() is None and time.monotonic() < deadline, \
                    f'no panel address printed:\n{self.output()[-3000:]}'
                time.sleep(0.2)
            self.url = found.group(1)
            assert self.url.startswith(f'http://127.0.0.1:{self.port}/?token='), self.url
            wait_for_server(self.url, STARTUP_TIMEOUT_S, self.launcher, self.output)
            self._ready = True
        return self.url

    def output(self) -> str:
        self.log.flush()
        self.log.seek(0)
        return self.log.read()

    def stop(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown()
        if self.launcher.poll() is None:
            os.killpg(self.launcher.pid, signal.SIGINT)  # Ctrl-C, as a terminal sends it
        self.launcher.wait(timeout=EXIT_TIMEOUT_S)
        output = self.output()
        self.log.close()
        assert 'Traceback' not in output, output[-3000:]


def wait_for_server(url: str, timeout_s: float, proc: subprocess.Popen, output) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        assert proc.poll() is None, f'stopped with {proc.returncode}:\n{output()[-3000:]}'
        try:
            with urllib.request.urlopen(url, timeout=2) as answer:
                if answer.status == 200:
                    return
        except OSError:
            pass
        assert time.monotonic() < deadline, f'{url} not served within {timeout_s} s:\n' \
            f'{output()[-3000:]}'
        time.sleep(0.2)


@pytest.fixture(scope='module')
def launched(chromium, tmp_path_factory):
    launched = Graph(tmp_path_factory.mktemp('panel_browser') / 'run')
    try:
        yield launched
    finally:
        launched.stop()


@pytest.fixture(scope='module')
def browser(chromium):
    with Browser(chromium, *DESKTOP) as browser:
        for domain in ('Page', 'Runtime', 'Network'):
            browser.call(f'{domain}.enable')
        browser.viewport(*DESKTOP)
        yield browser


@pytest.fixture(scope='module')
def screenshots(tmp_path_factory):
    """Where the screenshots go: pytest's tmp dir, and $EYEROBOT_SCREENSHOTS too if set."""
    folders = [tmp_path_factory.mktemp('screenshots')]
    if os.environ.get('EYEROBOT_SCREENSHOTS'):
        folders.append(Path(os.environ['EYEROBOT_SCREENSHOTS']))
    return folders


def until(browser: Browser, expression: str, timeout_s: float, what: str, tips=None):
    """The first truthy value of `expression` in the page; the watching node spins
    meanwhile (its queue keeps up)."""
    return browser.wait_for(expression, timeout_s, what, poll_s=0.05,
                            idle=time.sleep if tips is None else tips.spin)


def answer_to(browser: Browser, what: str, tips) -> str:
    """The page's answer line once the command `what` ('+x 10 um') is answered."""
    return until(browser, f'(() => {{ const a = document.getElementById("answer"); '
                 f'return /\\b(ok|refused)\\b/.test(a.className) && '
                 f'a.textContent.includes({what!r} + ": ") && a.textContent; }})()',
                 ANSWER_TIMEOUT_S, f'the answer to {what}', tips)


def assert_moved(moved_m, asked_um, what: str) -> None:
    moved_um = np.asarray(moved_m) / UM
    print(f'{what}: asked {asked_um} um, the true tip moved '
          f'{np.round(moved_um, 3).tolist()} um')  # pytest -s shows it
    assert np.all(np.abs(moved_um - asked_um) <= TOLERANCE_UM), \
        f'{what}: the tip moved {np.round(moved_um, 3).tolist()} um, asked {asked_um} um'


def test_without_a_graph_the_page_says_what_is_missing_and_reconnects(browser, launched):
    # A panel of its own, on a domain with no graph; the module's graph starts meanwhile.
    port = free_port()
    url = f'http://127.0.0.1:{port}/?token={TOKEN}'  # given: the same after the restart
    domain, lock = claim_domain_id()
    env = with_token(dict(os.environ, ROS_DOMAIN_ID=str(domain)))
    command = [sys.executable, script('eyerobot-panel'), '--ros-args', '-p', f'port:={port}']

    def start():
        return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env, text=True)

    def stop(panel):
        panel.send_signal(signal.SIGINT)
        output, _ = panel.communicate(timeout=EXIT_TIMEOUT_S)
        assert panel.returncode == 0 and 'Traceback' not in output, output[-3000:]

    panel = start()
    try:
        wait_for_server(url, STARTUP_TIMEOUT_S, panel, lambda: '')
        browser.open(url)
        shown = until(browser, f'{BANNERS}.includes("missing") && {BANNERS}', 10.0,
                      'the graph banner')
        assert f'The graph is not up: missing: {NEEDED_NODES}.' in shown, shown
        assert 'No controller status yet.' in shown, shown
        assert browser.evaluate(text_of('ctl-state')) == '—'
        stop(panel)
        # The server gone: a banner says so, the commands are off, it tries every second.
        shown = until(browser, f'{BANNERS}.includes("No connection") && {BANNERS}', 10.0,
                      'the closed banner')
        assert 'reconnecting every second' in shown, shown
        assert browser.evaluate('[...document.querySelectorAll("button")]'
                                '.every((b) => b.disabled)')
        connects = browser.evaluate('eyerobotPanel.stats.connects')
        panel = start()
        wait_for_server(url, STARTUP_TIMEOUT_S, panel, lambda: '')
        # Back by itself (within a second or two of the server), the banner gone.
        until(browser, f'eyerobotPanel.stats.connects > {connects} && '
              f'!{BANNERS}.includes("No connection")', 10.0, 'the page connected again')
        assert not browser.evaluate('document.querySelector("button[data-op=enter]")'
                                    '.disabled')
    finally:
        if panel.poll() is None:
            stop(panel)
        lock.close()


def test_enter_and_manual_moves_from_the_page_move_the_tip(browser, launched):
    url = launched.ready()
    tips = launched.tips
    started = time.monotonic()
    browser.open(url)
    # The graph up and the controller's status fresh: no banner, a state shown, and the
    # controller has the robot's measured state (before it, an entry is refused).
    until(browser, f'{text_of("ctl-state")} !== "—" && {BANNERS} === "" && '
          f'!{text_of("ctl-text")}.includes("waiting for the measured state")',
          STARTUP_TIMEOUT_S, 'the controller on the page with the measured state, no banner',
          tips)
    print(f'page up in {time.monotonic() - started:.1f} s')

    browser.click('button[data-op="enter"]')
    answer = answer_to(browser, 'enter', tips)
    assert re.match(r'#\d+ enter: entering', answer), answer
    started = time.monotonic()
    until(browser, f'{text_of("ctl-state")} === "IDLE" && '
          f'{text_of("ctl-text")}.includes("inside the eye: entry done")', ENTRY_TIMEOUT_S,
          'IDLE, inside the eye: entry done', tips)
    print(f'entered in {time.monotonic() - started:.1f} s (wall clock)')
    rest, before = tips.at_rest(after=tips.latest_stamp() - 1e-9)

    # +x, a click, at a step of 10 um (a click on its radio button).
    browser.click('input[name="step"][value="10"]')
    started = time.monotonic()
    browser.click('.pad button[data-axis="0"][data-sign="1"]')
    answer = answer_to(browser, '+x 10 um', tips)
    print(f'+x 10 um answered in {time.monotonic() - started:.2f} s: {answer}')
    assert 'reached' in answer and 'refused' not in answer, answer
    rest, after = tips.at_rest(after=rest)
    assert_moved(after - before, [10, 0, 0], '+x 10 um (a click)')

    # No key moves anything while a text input (here the shape list) has the focus.
    sent = browser.evaluate('document.querySelectorAll("#log li").length')
    browser.evaluate('document.getElementById("shape-name").focus()')
    browser.key('j')
    time.sleep(0.2)
    assert browser.evaluate('document.querySelectorAll("#log li").length') == sent
    browser.evaluate('document.activeElement.blur()')
    # +y by the keyboard: 2 (a step of 5 um), then i.
    browser.key('2')
    assert browser.evaluate('document.querySelector("input[name=step]:checked").value') == '5'
    browser.key('i')
    answer = answer_to(browser, '+y 5 um', tips)
    assert 'reached' in answer, answer
    rest, moved = tips.at_rest(after=rest)
    assert_moved(moved - after, [0, 5, 0], '+y 5 um (the keys 2, i)')

    # Every command in the log (a line each, its answer in place), with increasing ids.
    log = browser.evaluate('[...document.querySelectorAll("#log li")].map((l) => '
                           'l.textContent).reverse()')
    ids = [int(re.search(r'#(\d+) ', line).group(1)) for line in log]
    assert len(ids) == 3 and ids == sorted(set(ids)), log
    assert not any(line.endswith(': sent') for line in log), log
    # What came in was drawn, at most once a frame.
    stats = browser.evaluate('eyerobotPanel.stats')
    print(f'page: {stats}')
    assert stats['errors'] == 0 and 0 < stats['draws'] <= stats['frames'], stats
    assert browser.evaluate('eyerobotPanel.model.plan.length') > 10


def layout(browser: Browser) -> dict:
    """Where the cards are (CSS pixels) and how wide the page is."""
    return browser.evaluate("""(() => {
        const box = (s) => { const r = document.querySelector(s).getBoundingClientRect();
                             return {left: r.left, right: r.right, top: r.top,
                                     bottom: r.bottom, height: r.height}; };
        return {width: innerWidth, scroll: document.documentElement.scrollWidth,
                controls: box('.controls'), plane: box('#plane'), side: box('#side'),
                plots: box('.plots'), jog: box('.pad button')};
    })()""")


ATTACK_PAGE = """<!doctype html><title>another site</title><script>
  // What a page of another site can do in the operator's browser: open a WebSocket to the
  // panel on 127.0.0.1 (with the token, as if it had leaked, and without) and command.
  window.results = {};
  for (const [name, query] of [['token', '?token=TOKEN'], ['none', '']]) {
    const ws = new WebSocket('ws://127.0.0.1:PORT/ws' + query);
    ws.onopen = () => { window.results[name] = 'open'; ws.send('{"id": 1, "op": "enter"}'); };
    ws.onclose = (event) => { window.results[name] ??= `closed ${event.code}`; };
  }
</script>"""


def test_a_page_of_another_site_cannot_command_the_robot(browser, launched, tmp_path):
    url = launched.ready()
    tips = launched.tips
    browser.open(url)
    state = until(browser, f'{text_of("ctl-state")} !== "—" && {BANNERS} === "" && '
                  f'{text_of("ctl-state")}', STARTUP_TIMEOUT_S, 'the controller\'s state',
                  tips)
    rest, before = tips.at_rest(after=tips.latest_stamp() - 1e-9)
    # The other site: this machine's own address on another port is another origin.
    (tmp_path / 'index.html').write_text(ATTACK_PAGE.replace('PORT', str(launched.port))
                                         .replace('TOKEN', url.split('token=')[1]))
    site_port = free_port()
    site = subprocess.Popen([sys.executable, '-m', 'http.server', '--bind', '127.0.0.1',
                             str(site_port)], cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_for_server(f'http://127.0.0.1:{site_port}/', STARTUP_TIMEOUT_S, site, lambda: '')
        browser.open(f'http://127.0.0.1:{site_port}/')
        results = until(browser, 'Object.keys(window.results).length === 2 && '
                        'JSON.stringify(window.results)', ANSWER_TIMEOUT_S,
                        'both WebSockets of the other site to end', tips)
    finally:
        site.terminate()
        site.wait(EXIT_TIMEOUT_S)
    assert json.loads(results) == {'token': 'closed 1006', 'none': 'closed 1006'}, results
    refusals = re.findall(r'refused GET /ws from 127\.0\.0\.1: origin '
                          rf'http://127\.0\.0\.1:{site_port} is not the panel\'s own',
                          launched.output())
    assert len(refusals) == 2, launched.output()[-3000:]
    # Nothing moved: the tip at rest where it was; the panel's page shows the same state.
    time.sleep(1.0)
    _, now = tips.at_rest(after=-math.inf)
    assert np.allclose(now, before, atol=1e-9), (now - before) / UM
    browser.open(url)
    assert until(browser, f'{text_of("ctl-state")} !== "—" && {text_of("ctl-state")}',
                 STARTUP_TIMEOUT_S, 'the controller\'s state again', tips) == state


def test_the_page_fits_a_desktop_and_a_phone_with_screenshots(browser, launched,
                                                              screenshots):
    url = launched.ready()
    if not browser.evaluate('location.href').startswith(url):
        browser.open(url)
    # --manual: the delta node passes manual moves, and the page's switch says so
    until(browser, f'{text_of("manual-toggle")} === "manual moves: on"', 10.0,
          'the manual moves switch on')
    sizes = {}
    for name, (width, height), scale, mobile in (('desktop', DESKTOP, 1, False),
                                                 ('phone', PHONE, 2, True)):
        browser.viewport(width, height, scale, mobile)
        until(browser, f'innerWidth === {width}', 10.0, f'the {name} window')
        # Drawn at the new size: two animation frames after the resize.
        browser.evaluate('new Promise((done) => requestAnimationFrame(() => '
                         'requestAnimationFrame(done)))')
        time.sleep(0.3)
        box = layout(browser)
        assert box['scroll'] <= width, f'{name}: the page is wider than the window: {box}'
        if mobile:  # one column: the controls, then the views, one below the other
            assert box['plane']['top'] >= box['controls']['bottom'] and \
                box['side']['top'] >= box['plane']['bottom'] and \
                box['plots']['top'] >= box['side']['bottom'], box
            assert box['jog']['height'] >= 40, box  # a finger's size
        else:       # the views side by side, beside the controls
            assert box['plane']['left'] >= box['controls']['right'] and \
                box['side']['left'] >= box['plane']['right'] and \
                abs(box['side']['top'] - box['plane']['top']) < 1, box
        png = browser.screenshot(screenshots[0] / f'panel-{name}.png')
        for folder in screenshots[1:]:
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copy(screenshots[0] / f'panel-{name}.png', folder)
        size = png_size(png)
        print(f'{name}: {size[0]} x {size[1]} px, {len(png)} bytes, '
              f'{screenshots[-1] / f"panel-{name}.png"}')
        assert len(png) > MIN_PNG_BYTES and size[0] == width * scale, (size, len(png))
        sizes[name] = size
    browser.viewport(*DESKTOP)
    # Only the server was asked for anything: its files and its WebSocket.
    origin = f'http://127.0.0.1:{launched.port}'
    asked = [e['request']['url'] for e in browser.events_of('Network.requestWillBeSent')]
    sockets = [e['url'] for e in browser.events_of('Network.webSocketCreated')]
    ours = [urlsplit(u).path for u in asked if u.startswith(f'{origin}/')]
    assert set(ours) >= {'/', '/panel.js', '/panel.css'}, asked
    assert all(u.startswith('http://127.0.0.1:') or u.startswith('data:') for u in asked), \
        asked
    # The page's WebSocket carries the run's token, from the address it was opened with.
    assert f'ws://127.0.0.1:{launched.port}/ws?{urlsplit(url).query}' in sockets and \
        all(u.startswith('ws://127.0.0.1:') for u in sockets), sockets
    # And the page threw nothing all along.
    thrown = browser.events_of('Runtime.exceptionThrown')
    assert not thrown, [t['exceptionDetails'].get('exception', {}).get('description')
                        for t in thrown]


def test_a_shape_by_name_and_a_shape_file_from_the_page_are_planned(browser, launched,
                                                                    tmp_path):
    url = launched.ready()
    if not browser.evaluate('location.href').startswith(url):
        browser.open(url)
    tips = launched.tips
    until(browser, 'eyerobotPanel.model.plan.length > 0', STARTUP_TIMEOUT_S, 'a plan', tips)
    # A built-in shape: chosen in the list, then "plan it".
    browser.evaluate('(() => { const s = document.getElementById("shape-name"); '
                     's.value = "square"; s.dispatchEvent(new Event("change")); })()')
    browser.click('#shape-send')
    answer = answer_to(browser, 'shape square', tips)
    assert 'planned square' in answer, answer
    # A file of the seed's format ("index x y z", every point twice), read by the page.
    points = shapes.circle(step=0.1, radius=0.5)
    path = shapes.write_seed_file(points, tmp_path / 'small circle.txt')
    planned = browser.evaluate('eyerobotPanel.stats.states')
    before = browser.evaluate('JSON.stringify(eyerobotPanel.model.plan)')
    browser.set_file('#shape-file', path)
    answer = answer_to(browser, 'shape file small circle.txt', tips)
    assert 'planned' in answer and 'refused' not in answer, answer
    # The new plan drawn (it comes on its own topic, maybe after the answer and some
    # states: on a loaded machine the page still drew the square's), its trace begun afresh.
    until(browser, f'JSON.stringify(eyerobotPanel.model.plan) !== {json.dumps(before)} && '
          f'eyerobotPanel.stats.states > {planned} + 2', STARTUP_TIMEOUT_S,
          'the new plan and new states', tips)
    box = browser.evaluate('(() => { const p = eyerobotPanel.model.plan; '
                           'const xs = p.map((q) => q[0]); return [Math.min(...xs), '
                           'Math.max(...xs), eyerobotPanel.model.trace.length]; })()')
    print(f'{answer}; on the page: x from {box[0]} to {box[1]} mm, {box[2]} traced points')
    # The circle of radius 0.5 shape units is one unit wide: `scale` mm in the plane.
    scale_mm = float(re.search(r'scale ([\d.]+) mm/unit', answer).group(1))
    assert box[1] - box[0] == pytest.approx(scale_mm, rel=0.01), (box, answer)
    assert box[2] < 10, box  # the trace began afresh with the new plan
