"""Test isolation for every test process of the repository (and its children).

Each pytest run claims a ROS_DOMAIN_ID of its own, held by an exclusive file lock
for as long as the run lasts, so that two runs on one machine (two developers,
CI beside a session) never hear each other. Discovery stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Both go into os.environ before any
test starts, so rclpy in this process and every child process started by a test
inherit them.
"""

import os

from hypothesis import settings

from eyerobot_common.domains import claim_domain_id

# Property tests check results, never time: no per-example deadline (the machines
# are shared and noisy; speed is measured in bench/).
settings.register_profile('eyerobot', deadline=None, print_blob=True)
settings.load_profile('eyerobot')

_held_lock = None


def pytest_configure(config):
    global _held_lock
    domain_id, _held_lock = claim_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; the range above rules


def pytest_report_header(config):
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )
