"""eyerobot-ctl ends quietly on Ctrl-C, wherever in rclpy it lands: rclpy's handler shuts
the context down, and what was waiting or taking a message then fails with rclpy's error
(seen: `RuntimeError: Unable to convert call argument '0' to Python object` in the middle
of `status --follow`). An error without a Ctrl-C is not hidden."""

import pytest
import rclpy

from eyerobot_control import ctl


def test_an_error_after_ctrl_c_shut_rclpy_down_ends_the_command_as_done(monkeypatch):
    def interrupted(_ctl, _args):
        rclpy.shutdown()  # what rclpy's Ctrl-C handler does
        raise RuntimeError("Unable to convert call argument '0' to Python object")
    monkeypatch.setattr(ctl, 'run', interrupted)
    assert ctl.main(['status', '--follow']) == ctl.DONE


def test_an_error_without_ctrl_c_is_not_hidden(monkeypatch):
    def broken(_ctl, _args):
        raise RuntimeError('a bug')
    monkeypatch.setattr(ctl, 'run', broken)
    with pytest.raises(RuntimeError, match='a bug'):
        ctl.main(['status'])
    assert not rclpy.ok()  # and rclpy is shut down all the same
