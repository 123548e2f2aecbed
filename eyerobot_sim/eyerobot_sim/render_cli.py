"""`eyerobot-render`: a picture of the robot and the eye scene, headless.

    eyerobot-render -o robot.png                       # home pose, overview
    eyerobot-render -o eye.png --view eye --joints 0 0.07 0 -0.05 0.014 0
    eyerobot-render -o eye.png --scene my_scene.yaml --model my_robot.yaml

PyBullet's TinyRenderer draws the picture, no display needed. Joints are q0 .. q5 in
SI units (m, rad, m, rad, m, rad); joints beyond a limit are drawn, with a warning.
The format follows the extension of -o (PNG, or any that matplotlib writes: SVG,
PDF, JPEG, ...; another is refused with the list). Prints the picture's path. Exit
code 2, with a message on stderr, for bad arguments or a scene or model file that
cannot be read; 1 if the picture cannot be written; 141 (128 +
SIGPIPE, as the shell reports for seq or cat) when the reader of stdout has gone.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from eyerobot_common.cli import quiet_on_closed_pipe
from eyerobot_common.figures import figure_format, save_image
from eyerobot_kinematics import (
    JOINT_NAMES,
    ModelFileError,
    SceneFileError,
    limit_violations,
    load_model,
    load_scene,
)

from .bullet import pybullet
from .render import default_views, render_png, render_rgb
from .world import add_scene_bodies, load_robot


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='eyerobot-render', description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='\n'.join(__doc__.splitlines()[2:]))
    parser.add_argument('-o', '--output', metavar='FILE', type=Path, required=True,
                        help='the picture to write: .png, .svg, .pdf or any format '
                        'matplotlib writes (required)')
    parser.add_argument('--scene', metavar='FILE', type=Path,
                        help='scene file (default: the packaged scene.yaml)')
    parser.add_argument('--model', metavar='FILE', type=Path,
                        help='robot model file (default: the packaged robot.yaml)')
    parser.add_argument('--joints', metavar='Q', type=float, nargs=6,
                        help=f'joint values {" ".join(JOINT_NAMES)} [m, rad, m, rad, m, rad] '
                        '(default: all 0, the home pose)')
    parser.add_argument('--view', choices=('overview', 'eye', 'axis'), default='overview',
                        help='camera: overview, the robot and the eye; eye, a close-up of '
                        'the needle entering the eye; axis, into the eye along the trocar '
                        '(default %(default)s)')
    parser.add_argument('--width', metavar='PIXELS', type=int, default=800,
                        help='width of the picture (default %(default)d pixels)')
    parser.add_argument('--height', metavar='PIXELS', type=int, default=600,
                        help='height of the picture (default %(default)d pixels)')
    return parser


@quiet_on_closed_pipe
def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.width <= 0 or args.height <= 0:
        parser.error('--width and --height must be > 0')
    try:
        fmt = figure_format(args.output)
    except ValueError as error:
        parser.error(str(error))
    q = np.zeros(6) if args.joints is None else np.array(args.joints)
    if not np.all(np.isfinite(q)):
        parser.error('--joints must be finite numbers')
    try:
        model = load_model(args.model)
        scene = load_scene(args.scene)
    except (ModelFileError, SceneFileError) as error:
        parser.error(str(error))
    for violation in limit_violations(q, model):
        print(f'eyerobot-render: warning: {violation}', file=sys.stderr)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        load_robot(client, model, q)
        add_scene_bodies(client, scene)
        view = default_views(scene)[args.view]._asdict()
        if fmt == 'png':  # our own writer: no matplotlib needed
            path = render_png(client, args.output, args.width, args.height, **view)
        else:
            path = save_image(args.output, render_rgb(client, args.width, args.height, **view))
    except OSError as error:
        print(f'eyerobot-render: error: cannot write {args.output}: {error}', file=sys.stderr)
        return 1
    finally:
        pybullet.disconnect(client)
    print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
