"""The repository is the ROS 2 workspace DESIGN.md describes, installed in .venv."""

import importlib.metadata
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package
from package_imports import PYTHON_PACKAGES, REPO

ALL_PACKAGES = ['eyerobot_msgs', *PYTHON_PACKAGES]
ROS_MODULE_PREFIXES = ('rclpy', 'rcl_', 'rmw', 'rosidl', 'std_msgs', 'geometry_msgs')


def _clean_env() -> dict[str, str]:
    """An environment as a new user's shell has it: nothing ROS, nothing sourced."""
    return {'PATH': '/usr/local/bin:/usr/bin:/bin', 'HOME': os.environ.get('HOME', '/'),
            'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID']}


@pytest.mark.parametrize('package', ALL_PACKAGES)
def test_package_xml_is_valid_and_names_the_package(package):
    # catkin_pkg is what ament and colcon read package.xml with; it is strict
    # about e-mail addresses and the format-3 schema.
    manifest = parse_package(str(REPO / package / 'package.xml'))
    assert manifest.name == package
    build_type = ET.parse(REPO / package / 'package.xml').find('export/build_type').text
    assert build_type == ('ament_cmake' if package == 'eyerobot_msgs' else 'ament_python')


def test_msgs_package_is_a_rosidl_interface_package():
    manifest = parse_package(str(REPO / 'eyerobot_msgs' / 'package.xml'))
    assert 'rosidl_interface_packages' in [group.name for group in manifest.member_of_groups]
    assert 'rosidl_generate_interfaces' in (REPO / 'eyerobot_msgs' / 'CMakeLists.txt').read_text()


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_python_package_has_the_ament_python_skeleton(package):
    root = REPO / package
    assert (root / 'resource' / package).is_file()
    assert (root / package / '__init__.py').is_file()
    assert f"package_name = '{package}'" in (root / 'setup.py').read_text()
    assert importlib.metadata.version(package) == parse_package(str(root / 'package.xml')).version


@pytest.mark.parametrize('package', ALL_PACKAGES)
def test_package_is_in_the_ament_index_of_the_venv(package):
    code = ('from ament_index_python.packages import get_package_share_directory as g; '
            f'print(g({package!r}))')
    result = subprocess.run([sys.executable, '-c', code], env=_clean_env(), text=True,
                            capture_output=True, timeout=60)
    assert result.returncode == 0, result.stderr
    share = Path(result.stdout.strip().splitlines()[-1])
    assert (share / 'package.xml').is_file()


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_console_scripts_load_and_are_on_the_venv_path(package):
    for entry_point in importlib.metadata.distribution(package).entry_points:
        if entry_point.group == 'console_scripts':
            assert callable(entry_point.load()), entry_point
            assert shutil.which(entry_point.name, path=str(Path(sys.executable).parent))


def test_set_up_venv_works_with_nothing_sourced():
    # The command of the "done when", in an environment with nothing set by hand.
    code = 'import rclpy, pybullet, mcap; from eyerobot_msgs.msg import ControllerStatus'
    result = subprocess.run([sys.executable, '-c', code], env=_clean_env(), text=True,
                            capture_output=True, timeout=60)
    assert result.returncode == 0, result.stderr


def test_kinematics_imports_no_ros():
    code = ('import pkgutil, importlib, sys, eyerobot_kinematics as k\n'
            'for m in pkgutil.walk_packages(k.__path__, k.__name__ + "."):\n'
            '    importlib.import_module(m.name)\n'
            'print(" ".join(sorted(sys.modules)))')
    result = subprocess.run([sys.executable, '-c', code], env=_clean_env(), text=True,
                            capture_output=True, timeout=60)
    assert result.returncode == 0, result.stderr
    modules = result.stdout.split()
    assert 'eyerobot_kinematics' in modules
    ros = [m for m in modules if m.startswith(ROS_MODULE_PREFIXES)]
    ours = [m for m in modules if m.startswith('eyerobot_') and
            not m.startswith('eyerobot_kinematics') and m != 'eyerobot_env']
    assert ros == [] and ours == []
