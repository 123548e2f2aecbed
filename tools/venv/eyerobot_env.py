"""Environment defaults for every Python process of the project's .venv.

`make setup` installs this module and `eyerobot_env.pth` into the venv's
site-packages, so that it runs at interpreter start-up, before the ROS wheels'
own start-up hook (`ros_wheels_bootstrapper.pth`, which re-executes Python
once with LD_LIBRARY_PATH set, passing this environment on).

- AMENT_PREFIX_PATH gets the venv prefix, where eyerobot_msgs and the ROS
  wheels keep their ament index; `get_package_share_directory` needs it and
  the wheels do not set it.
- ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST: nodes of this venv
  find only nodes on this machine unless the user sets another range
  (SUBNET, for nodes on several machines).
"""

import os
import sys


def _apply() -> None:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix, *prefixes])
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


_apply()
