"""The Foxglove layout of eyerobot (`layouts/eyerobot.json`), built with foxglove-sdk's
typed layout classes so that every topic, field and service it names is the graph's:

- left, a 3D panel in frame `base` on the eye: the robot from `/robot_description`
  and `/tf`, the scene and the traced path (markers);
- right, plots of the tip error and the RCM error (controller/status, [m]) and of the
  trocar force (sim/trocar_force, [N]), the controller's state over time, and a row of
  buttons: enter the eye, trace, hold, resume, stop (the controller's services);
- a second tab, "Drive": the nodes' parameters and a Publish panel for manual deltas.

    .venv/bin/python -m eyerobot_foxglove.layout > eyerobot_foxglove/layouts/eyerobot.json
"""

import json

import foxglove.layouts as fl

from eyerobot_common import graph
from eyerobot_kinematics import default_scene
from eyerobot_msgs.msg import TaskDelta

STATUS, FORCE = graph.CONTROLLER_STATUS.name, graph.SIM_TROCAR_FORCE.name
BUTTONS = ((graph.ENTER_EYE, 'Enter the eye', '#2e7d32'), (graph.TRACE, 'Trace', '#1565c0'),
           (graph.HOLD, 'Hold', '#f9a825'), (graph.RESUME, 'Resume', '#1565c0'),
           (graph.STOP, 'Stop', '#c62828'))
# The Publish panel's starting message: a 10 um move along x of base.
MANUAL_DELTA_EXAMPLE = {'header': {'frame_id': graph.BASE_FRAME}, 'index': 1,
                        'source': TaskDelta.SOURCE_MANUAL,
                        'delta': {'x': 1e-5, 'y': 0.0, 'z': 0.0}}


def _three_d() -> fl.ThreeDeePanel:
    eye = [float(v) for v in default_scene().eye_centre]
    marker = fl.BaseRendererRosMarkerTopicSettings(visible=True)
    return fl.ThreeDeePanel(title='the robot in the eye', config=fl.ThreeDeeConfig(
        follow_tf=graph.BASE_FRAME, fixed_frame=graph.BASE_FRAME,
        camera_state=fl.ThreeDeeCameraState(distance=0.12, perspective=True, phi=60.0,
                                            target=tuple(eye)),
        topics={graph.ROBOT_DESCRIPTION.name: fl.BaseRendererUrdfTopicSettings(
                    visible=True, control_mode='transforms'),
                graph.VIZ_SCENE.name: marker, graph.VIZ_TRACED_PATH.name: marker}))


def _plot(title: str, series) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=value, label=label) for value, label in series]))


def layout() -> fl.Layout:
    plots = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=_plot('tip and RCM error [m]', [
            (f'{STATUS}.tip_error', 'tip error'), (f'{STATUS}.rcm_error', 'RCM error')])),
        fl.SplitItem(content=_plot('trocar force [N]', [
            (f'{FORCE}.wrench.force.{axis}', f'force {axis}') for axis in 'xyz'])),
        fl.SplitItem(proportion=0.5, content=fl.StateTransitionsPanel(
            title='controller state', config=fl.StateTransitionsConfig(paths=[
                fl.StateTransitionsSeries(value=f'{STATUS}.state', label='state')]))),
        fl.SplitItem(proportion=0.4, content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=fl.ServiceCallPanel(title=text, config=fl.ServiceCallConfig(
                service_name=spec.name, request_payload='{}', button_text=text,
                button_color=color, editing_mode=False, timeout_seconds=10.0)))
            for spec, text, color in BUTTONS])),
    ])
    watch = fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1.4, content=_three_d()), fl.SplitItem(content=plots)])
    drive = fl.SplitContainer(direction='row', items=[
        fl.SplitItem(content=fl.ParametersPanel(title='parameters')),
        fl.SplitItem(content=fl.PublishPanel(title='manual delta', config=fl.PublishConfig(
            topic_name=graph.MANUAL_DELTA.name, datatype=graph.MANUAL_DELTA.type,
            button_text='Move', value=json.dumps(MANUAL_DELTA_EXAMPLE, indent=2))))])
    return fl.Layout(content=fl.TabContainer(tabs=[
        fl.TabItem(title='Watch', content=watch), fl.TabItem(title='Drive', content=drive)]))


def layout_json() -> str:
    """The layout as the file holds it (indented, one trailing newline)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + '\n'


def main() -> None:
    print(layout_json(), end='')


if __name__ == '__main__':
    main()
