"""eyerobot_common.nodes.wait_for_service: a wait bounded by the wall clock."""

import time

from eyerobot_common.nodes import wait_for_service


class SlowClient:
    """A client whose server appears after `ready_after` checks, each check taking
    `check_s` of wall clock (a process that waits for the CPU of a loaded machine)."""

    class context:  # noqa: N801 (rclpy's Client.context)
        @staticmethod
        def ok():
            return True

    def __init__(self, check_s: float, ready_after: int | None = None):
        self.check_s, self.ready_after, self.checks = check_s, ready_after, 0

    def service_is_ready(self) -> bool:
        self.checks += 1
        time.sleep(self.check_s)
        return self.ready_after is not None and self.checks > self.ready_after


def test_the_wait_ends_at_its_timeout_however_slow_each_check_is():
    # rclpy's Client.wait_for_service(1.0) counts only its 0.25 s sleeps: four of them
    # and six checks here, 7 s for a 1 s wait. Ours looks at the clock after a check:
    # after the first (at least 1 s) the time is up.
    client = SlowClient(check_s=1.0)
    assert wait_for_service(client, 1.0) is False
    assert client.checks == 1


def test_a_server_that_appears_within_the_timeout_is_found():
    client = SlowClient(check_s=0.0, ready_after=3)
    assert wait_for_service(client, 60.0) is True
    assert client.checks == 4


def test_a_server_that_is_there_is_found_without_waiting():
    client = SlowClient(check_s=0.0, ready_after=0)
    assert wait_for_service(client, 0.001) is True and client.checks == 1
