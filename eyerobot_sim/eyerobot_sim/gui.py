"""The PyBullet window (the sim node's `gui:=true`): a view of the simulation, never the
simulation itself.

The physics runs in its own DIRECT client, exactly as without the window. The window is
a child process at the lowest CPU priority with a copy of the robot, the scene and the
planned path in PyBullet's GUI client; `GuiView.show()` sends it the joints at most
`rate_hz` times a second, a few bytes through a pipe. Why: docs/architecture.md,
"eyerobot_sim".
"""

import math
import multiprocessing
import os
import time

import numpy as np

from eyerobot_kinematics import RobotModel, Scene, default_model

DEFAULT_RATE_HZ = 20.0
WINDOW = (800, 600)  # [pixels]
START_TIMEOUT_S = 60.0
ANSWER_TIMEOUT_S = 10.0


class GuiView:
    """The PyBullet window, in a child process: the robot's copy at the joints `show()`
    gets, the scene, the planned path."""

    def __init__(self, scene: Scene, model: RobotModel | None = None,
                 rate_hz: float = DEFAULT_RATE_HZ, window=WINDOW):
        if not os.environ.get('DISPLAY'):
            raise ValueError('gui:=true needs a display (DISPLAY is not set); run without '
                             'the window, or under xvfb-run')
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f'the window rate must be > 0 Hz, got {rate_hz}')
        self.period_s = 1.0 / rate_hz
        self._shown_at = -math.inf
        context = multiprocessing.get_context('spawn')  # no copy of the node's threads
        self._pipe, child = context.Pipe()
        self._process = context.Process(target=_window, name='eyerobot-window', daemon=True,
                                        args=(child, scene, model or default_model(), window))
        self._process.start()
        child.close()
        if not self._pipe.poll(START_TIMEOUT_S):
            self.close()
            raise ValueError('the PyBullet window did not open within '
                             f'{START_TIMEOUT_S:.0f} s')
        answer = self._pipe.recv()
        if answer != 'ready':
            self.close()
            raise ValueError(f'cannot open the PyBullet window: {answer}')

    def show(self, q, now_s: float | None = None) -> bool:
        """Put the copy at joints `q` (6,), unless a frame was shown less than a period ago
        (wall clock); True if it was. A window closed by its user is left alone."""
        now_s = time.monotonic() if now_s is None else now_s
        if now_s - self._shown_at < self.period_s:
            return False
        self._shown_at = now_s
        return self._send(('show', np.asarray(q, dtype=float).tolist()))

    def show_path(self, points) -> None:
        """The planned path (N, 3) in base [m], instead of the one before."""
        self._send(('path', np.asarray(points, dtype=float).reshape(-1, 3).tolist()))

    def query(self) -> dict:
        """What the window shows: its camera and the copy's joints (for tests)."""
        self._send(('query', None))
        if not self._pipe.poll(ANSWER_TIMEOUT_S):
            raise TimeoutError('the window did not answer')
        return self._pipe.recv()

    def _send(self, message) -> bool:
        try:
            self._pipe.send(message)
            return True
        except (BrokenPipeError, OSError):
            return False

    def close(self) -> None:
        self._send(('close', None))
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(5.0)
        self._pipe.close()


def _window(pipe, scene: Scene, model: RobotModel, window) -> None:
    """The child process: the window, drawn on each 'show'; ends on 'close' or when the
    parent goes."""
    os.nice(19)  # PyBullet's GUI threads spin: they get what the graph leaves
    quiet = os.open(os.devnull, os.O_WRONLY)  # its GUI's chatter (threads, GL) on stdout
    os.dup2(quiet, 1)
    from .bullet import pybullet
    from .render import default_views
    from .world import PATH_RGBA, add_path_markers, add_scene_bodies, load_robot
    try:
        c = pybullet.connect(pybullet.GUI, options=f'--width={window[0]} --height={window[1]}')
        if c < 0:
            raise RuntimeError('no connection to the display')
        for flag in (pybullet.COV_ENABLE_GUI, pybullet.COV_ENABLE_SHADOWS):
            pybullet.configureDebugVisualizer(flag, 0, physicsClientId=c)
        pybullet.setGravity(0, 0, 0, physicsClientId=c)
        robot, joints = load_robot(c, model)
        add_scene_bodies(c, scene)
        view = default_views(scene)['eye']
        pybullet.resetDebugVisualizerCamera(view.distance_m, view.yaw_deg, view.pitch_deg,
                                            view.target, physicsClientId=c)
        # The render thread takes the camera with its next frame: draw until it has.
        deadline = time.monotonic() + START_TIMEOUT_S / 2
        while abs(pybullet.getDebugVisualizerCamera(physicsClientId=c)[10] -
                  view.distance_m) > 1e-6 and time.monotonic() < deadline:
            pybullet.stepSimulation(physicsClientId=c)
            time.sleep(0.01)
        # From now on a frame only when this client is stepped (on 'show'), never in
        # between. Set before the bodies are drawn, the window showed only its
        # background under Xvfb (PyBullet 3.2, software OpenGL): set it after.
        pybullet.configureDebugVisualizer(pybullet.COV_ENABLE_SINGLE_STEP_RENDERING, 1,
                                          physicsClientId=c)
    except Exception as error:  # noqa: BLE001 (told to the parent, which refuses)
        pipe.send(f'{type(error).__name__}: {error}')
        return
    pipe.send('ready')
    path: list[int] = []
    try:
        while True:
            try:
                kind, value = pipe.recv()
            except (EOFError, OSError):
                return  # the parent has gone
            if kind == 'close' or not pybullet.isConnected(c):
                return
            if kind == 'show':
                for index, angle in zip(joints, value, strict=True):
                    pybullet.resetJointState(robot, index, angle, physicsClientId=c)
                pybullet.stepSimulation(physicsClientId=c)  # draws the frame
            elif kind == 'path':
                for body in path:
                    pybullet.removeBody(body, physicsClientId=c)
                path = add_path_markers(c, np.array(value), rgba=PATH_RGBA) \
                    if len(value) > 1 else []
                pybullet.stepSimulation(physicsClientId=c)
            elif kind == 'query':
                camera = pybullet.getDebugVisualizerCamera(physicsClientId=c)
                pipe.send({'distance': camera[10], 'yaw': camera[8], 'pitch': camera[9],
                           'target': list(camera[11]), 'path_bodies': len(path),
                           'bodies': pybullet.getNumBodies(physicsClientId=c),
                           'joints': [pybullet.getJointState(robot, i, physicsClientId=c)[0]
                                      for i in joints]})
    finally:
        if pybullet.isConnected(c):
            pybullet.disconnect(c)
