"""The one main of every eyerobot node: init, spin until Ctrl-C or SIGTERM, shut down."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def run_node(make_node, program: str, args=None, before_destroy=None) -> None:
    """Init rclpy, spin the node `make_node()` builds until Ctrl-C or SIGTERM, shut down.

    A ValueError while building (a bad parameter or file; ParameterError is one) is
    printed as one line `<program>: <message>` and exits with code 2.
    `before_destroy(node)` runs before the node is destroyed, also after a signal
    (the recorder closes its bag there).
    """
    rclpy.init(args=args)  # rclpy turns SIGINT and SIGTERM into a shutdown
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        print(f'{program}: {error}', file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        if node is not None:
            if before_destroy is not None:
                before_destroy(node)
            node.destroy_node()
        rclpy.try_shutdown()
