"""The demo's options become the launcher's parameter changes, which the params check takes."""

from pathlib import Path

import pytest

from eyerobot_bringup.demo import demo_changes, parse_args
from eyerobot_bringup.launch import apply_changes, default_params_file, load_params


@pytest.mark.parametrize('noise_um', [0.0, 0.1, 1.0, 2.5, 1e-5])
def test_the_sensor_noise_reaches_the_simulator_as_a_float(noise_um):
    # 0.1 um was written 1e-07, which YAML reads as a string: every --noise-um was refused.
    args = parse_args(['--noise-um', str(noise_um)])
    sections = apply_changes(load_params(default_params_file()),
                             demo_changes(args, Path('bag')))
    noise = sections['/eyerobot/sim']['sensor_noise_std']
    assert noise == pytest.approx([noise_um * 1e-6] * 5 + [0.0], rel=1e-12, abs=0.0)
    assert all(isinstance(v, float) for v in noise)
