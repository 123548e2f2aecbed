"""The PyBullet window (`gui:=true`, eyerobot_sim.gui) on a virtual display (Xvfb, installed
by the fixture where it is missing): it opens aimed at the eye, shows the joints it is
given at most its rate, and draws the planned path; without a display it is refused
with one line. The physics never runs in the window's client (the --gui demo's speed:
bench/gui.py)."""

import json
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from graph_testing import script
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S
from system_packages import installed

PROBE = r'''
import json, math
import numpy as np
from eyerobot_kinematics import default_scene
from eyerobot_sim.gui import GuiView
from eyerobot_sim.render import default_views

scene = default_scene()
view = GuiView(scene, rate_hz=20.0)
q = [0.001, 0.02, -0.002, -0.01, 0.004, 0.3]
shown = [view.show(q, now_s=10.0), view.show(np.zeros(6), now_s=10.01),
         view.show(np.zeros(6), now_s=10.06)]
view.show(q, now_s=11.0)
shown_q = view.query()
circle = [(scene.shape_centre + 1e-3 * (math.cos(a) * scene.shape_plane_axes[0] +
           math.sin(a) * scene.shape_plane_axes[1])).tolist() for a in np.linspace(0, 6.28, 40)]
view.show_path(circle)
with_path = view.query()
view.show_path(circle)  # again: the old markers go
again = view.query()
eye = default_views(scene)['eye']
result = {**shown_q, 'expected': [eye.distance_m, eye.yaw_deg, eye.pitch_deg, list(eye.target)],
          'shown': shown, 'q': q, 'path_bodies': with_path['path_bodies'],
          'again': again['bodies'] - with_path['bodies']}
view.close()
print('RESULT ' + json.dumps(result), flush=True)
'''


SCREEN = (1280, 800)  # the virtual display's [pixels]; the window is 800 x 600 in its corner


@pytest.fixture(scope='module')
def framebuffer(tmp_path_factory) -> Path:
    """Where Xvfb keeps its screen (an XWD file, read as a screenshot)."""
    return tmp_path_factory.mktemp('screen')


@pytest.fixture(scope='module')
def display(framebuffer):
    xvfb, why = installed('xvfb', 'Xvfb')
    if xvfb is None:
        pytest.skip(f'no virtual display: {why}')
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, '-displayfd', str(write), '-screen', '0',
                               f'{SCREEN[0]}x{SCREEN[1]}x24', '-fbdir', str(framebuffer),
                               '-nolisten', 'tcp'], pass_fds=(write,), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        with os.fdopen(read) as numbers:
            number = numbers.readline().strip()  # Xvfb writes its display once it is up
        if not number:
            pytest.skip('Xvfb did not start')
        yield f':{number}'
    finally:
        server.terminate()
        server.wait(timeout=10)


def screenshot(framebuffer: Path) -> np.ndarray:
    """The virtual display's screen now, (height, width, 3) RGB: Xvfb's -fbdir file, an
    XWD image (a header of 25 big-endian words, the window's name, the colour map, then
    the pixels: 32 bits each, blue, green, red, unused, on this server)."""
    data = (framebuffer / 'Xvfb_screen0').read_bytes()
    header = struct.unpack('>25I', data[:100])
    size, width, height, bits, per_line, colours = (header[0], header[4], header[5],
                                                    header[11], header[12], header[19])
    assert bits == 32, f'{bits} bits a pixel'
    start = size + colours * 12
    pixels = np.frombuffer(data[start:start + per_line * height], dtype=np.uint8)
    return pixels.reshape(height, per_line)[:, :width * 4].reshape(height, width, 4)[..., 2::-1]


# The window's view: 800 x 600 pixels in the screen's top-left corner (gui.WINDOW).
SHOWN_TIMEOUT_S = 30.0
WINDOW_PROBE = r'''
import sys, time
from eyerobot_kinematics import default_scene
from eyerobot_sim.gui import GuiView
view = GuiView(default_scene(), rate_hz=20.0)
for i in range(20):  # a frame on each show
    view.show([0.0] * 6, now_s=float(i))
    time.sleep(0.05)
view.query()  # every show drawn
print('SHOWN', flush=True)
sys.stdin.readline()  # until the test has its screenshot
view.close()
'''


def test_a_screenshot_of_the_window_shows_the_robot_and_the_eye(display, framebuffer, tmp_path):
    """(Under Xvfb the window showed one flat colour: single-step rendering set before
    the bodies were drawn.) The picture holds the retina's red (0.80, 0.22, 0.18, behind
    the translucent eyeball) and the robot's grey and blue parts, over PyBullet's
    background."""
    window = subprocess.Popen([sys.executable, '-c', WINDOW_PROBE], text=True,
                              env={**os.environ, 'DISPLAY': display}, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        line = window.stdout.readline()
        assert line.strip() == 'SHOWN', line + window.stderr.read()[-2000:]
        picture = screenshot(framebuffer)
    finally:
        window.communicate('\n', timeout=EXIT_TIMEOUT_S)
    from PIL import Image
    Image.fromarray(picture.copy()).save(tmp_path / 'window.png')  # to look at
    assert picture.shape == (SCREEN[1], SCREEN[0], 3)
    view = picture[:600, :800].astype(int)
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    background = np.all(view == view[0, 0], axis=-1)
    red = (r > g + 60) & (r > b + 60)
    blue = (b > r + 60) & (b > g + 60)
    grey = (abs(r - g) < 12) & (abs(g - b) < 12) & ~background
    share = {name: float(mask.mean()) for name, mask in
             (('background', background), ('red', red), ('blue', blue), ('grey', grey))}
    assert 0.5 < share['background'] < 0.99, share  # something drawn, on the background
    assert share['red'] > 0.02 and share['grey'] > 0.01 and share['blue'] > 0.001, share


def _probe(env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True,
                          timeout=120, env=env, stdin=subprocess.DEVNULL)


def test_the_window_opens_aimed_at_the_eye_and_shows_what_it_is_given(display):
    result = _probe({**os.environ, 'DISPLAY': display})
    lines = [line for line in result.stdout.splitlines() if line.startswith('RESULT ')]
    assert result.returncode == 0 and lines, result.stdout[-2000:] + result.stderr[-2000:]
    got = json.loads(lines[0][len('RESULT '):])
    distance, yaw, pitch, target = got['expected']
    assert got['distance'] == pytest.approx(distance, rel=1e-4)
    assert got['yaw'] == pytest.approx(yaw, abs=1e-3)
    assert got['pitch'] == pytest.approx(pitch, abs=1e-3)
    assert got['target'] == pytest.approx(target, abs=1e-6)
    assert got['shown'] == [True, False, True]  # at most 20 frames a second
    assert got['joints'] == pytest.approx(got['q'], abs=1e-9)
    assert got['path_bodies'] >= 1 and got['again'] == 0


def test_without_a_display_the_window_is_refused_with_one_line():
    env = {k: v for k, v in os.environ.items() if k != 'DISPLAY'}
    result = _probe(env)
    assert result.returncode == 1
    assert 'ValueError: gui:=true needs a display (DISPLAY is not set)' in result.stderr


def test_the_sim_node_with_the_window_serves_the_loop(display):
    # gui:=true as the demo's --gui sets it: the node starts, publishes its state and
    # stops cleanly (the window is its child).
    env = {**os.environ, 'DISPLAY': display}
    sim = subprocess.Popen([sys.executable, script('eyerobot-sim'), '--ros-args', '-p',
                            'gui:=true', '-p', 'fidelity:=ideal'], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        lines = []
        for line in sim.stdout:
            lines.append(line)
            if 'simulator up' in line or time.monotonic() > deadline:
                break
        assert any('simulator up' in line for line in lines), ''.join(lines)
    finally:
        sim.send_signal(signal.SIGINT)
        try:
            rest, _ = sim.communicate(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            sim.kill()  # not left to talk to the next tests
            rest, _ = sim.communicate()
    assert sim.returncode == 0, rest
    assert 'Traceback' not in ''.join(lines) + rest
