"""A control law's response to one step, in-process: how it approaches a target.

The tracing runs of `eyerobot-demo --compare` hand each sample over as soon as the tip
is within the reach tolerance, so an overshoot barely shows in them. Here one law
takes one manual delta (default 50 um along the drawing plane's x axis, the needle
through the RCM at the shape centre) on the simulator core and keeps running after
the reach, so the tip settles where the law leaves it. The tip is the robot's: the
rigid needle's on the true joints (the loop's own dynamics; how far the needle bends
in the trocar the tracing runs show). The controller core and the simulator core run
in one loop (no ROS), with the demo's control period.
"""

from dataclasses import dataclass

import numpy as np

STEP_M = 50e-6
SETTLE_PERIODS = 50   # before the step: the robot comes to rest
PERIODS = 200         # after it


@dataclass(frozen=True)
class StepResponse:
    times_s: np.ndarray     # (N,) since the delta [s]
    progress_m: np.ndarray  # (N,) the rigid tip's signed distance past the goal, along the step
    reach_time_s: float | None  # when the controller counted the step as reached
    overshoot_m: float      # the largest distance past the goal (0: never past it)
    final_m: float          # where the tip settled: progress at the end


def step_response(law: str, control_period_s: float, fidelity: str,
                  controller_parameters: dict | None = None,
                  step_m: float = STEP_M) -> StepResponse:
    from eyerobot_control.control import Event

    from .experiment import Experiment

    experiment = Experiment(law=law, fidelity=fidelity, task='hold', params={
        'controller': controller_parameters or {}, 'control_period_s': control_period_s})
    direction = experiment.scene.shape_plane_axes[0]
    with experiment:
        experiment.reset()
        for _ in range(SETTLE_PERIODS):
            experiment.period()
        first = experiment.step(step_m * direction)
        refused = [e for e in first.events if e[0] == Event.REFUSED]
        if refused:
            raise RuntimeError(refused[0][3])
        goal = experiment.controller.command.goal
        progress, reach = [], None
        for k in range(PERIODS):
            out = first if k == 0 else experiment.step()
            if reach is None and any(e[0] == Event.REACHED for e in out.events):
                reach = (k + 1) * control_period_s
            progress.append(float((experiment.sim.rigid_tip_pose()[:3, 3] - goal) @ direction))
    progress = np.array(progress)
    return StepResponse(np.arange(1, PERIODS + 1) * control_period_s, progress, reach,
                        max(0.0, float(progress.max())), float(progress[-1]))
