"""`eyerobot-urdf`: print the robot's URDF, generated from a robot model file.

    eyerobot-urdf                      # the packaged robot.yaml
    eyerobot-urdf --model my_robot.yaml > eyerobot.urdf
    eyerobot-urdf --mesh-dir meshes/   # cylinder visuals as OBJ files (true size in PyBullet)

The links and joints come from the kinematics model (the DH table of robot.yaml).
Exit code 2, with a message on stderr, for a model file that cannot be read or does
not describe this robot; 141 (128 + SIGPIPE, as the shell reports for seq or cat)
when the reader of stdout has gone (`eyerobot-urdf | head -1`).
"""

import argparse
import sys
from pathlib import Path

from eyerobot_common.cli import quiet_on_closed_pipe
from eyerobot_kinematics import ModelFileError, load_model

from .urdf import robot_urdf


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='eyerobot-urdf', description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='\n'.join(__doc__.splitlines()[2:]))
    parser.add_argument('--model', metavar='FILE', type=Path,
                        help='robot model file (default: the packaged robot.yaml)')
    parser.add_argument('--mesh-dir', metavar='DIR', type=Path,
                        help='write the cylinder visuals as OBJ meshes into DIR (created if '
                        'missing) and refer to them by absolute path; PyBullet draws '
                        'primitive cylinders 1 mm too thick in radius (default: none, the '
                        'cylinders as URDF primitives)')
    return parser


@quiet_on_closed_pipe
def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        model = load_model(args.model)
    except ModelFileError as error:
        parser.error(str(error))  # exits with code 2
    if args.mesh_dir is not None:
        try:
            args.mesh_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            parser.error(f'cannot create the mesh directory: {error}')
    sys.stdout.write(robot_urdf(model, mesh_dir=args.mesh_dir))
    return 0


if __name__ == '__main__':
    sys.exit(main())
