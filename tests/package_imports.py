"""What each package of the repository imports, read from its source (ast), as the
dependency keys of package.xml: a ROS package by its name, a Python library by its
rosdep key (python3-...). The standard library and the package itself are left out."""

import ast
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# The repository's ament_python packages, bottom layer first.
PYTHON_PACKAGES = ['eyerobot_kinematics', 'eyerobot_common', 'eyerobot_planner', 'eyerobot_sim',
                   'eyerobot_control', 'eyerobot_recording', 'eyerobot_viz',
                   'eyerobot_foxglove', 'eyerobot_panel', 'eyerobot_bringup']
# Python libraries from PyPI and their rosdep keys.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
    'pybullet': 'python3-pybullet', 'mcap': 'python3-mcap', 'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis', 'foxglove': 'python3-foxglove-sdk',
    'websockets': 'python3-websockets', 'aiohttp': 'python3-aiohttp',
    'rosbags': 'python3-rosbags', 'distributed': 'python3-distributed',
    'pyarrow': 'python3-pyarrow',
}


def imported_modules(files) -> set[str]:
    """Top-level names of every absolute import in `files` (also those inside functions)."""
    found = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
            if isinstance(node, ast.Import):
                found |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found.add(node.module.split('.')[0])
    return {name for name in found if name not in sys.stdlib_module_names}


def dependency_keys(modules) -> set[str]:
    return {ROSDEP_KEYS.get(name, name) for name in modules}


def package_dependencies(package: str) -> tuple[set[str], set[str]]:
    """(run-time keys, test-only keys) of a Python package of the repository. Test-only:
    what its test/ folder imports beyond the run time, less the test folder's own helper
    modules; pytest always (it runs them)."""
    root = REPO / package
    run = dependency_keys(imported_modules((root / package).rglob('*.py'))) - {package}
    test_dir = root / 'test'
    helpers = {p.stem for p in test_dir.glob('*.py')} if test_dir.is_dir() else set()
    tests = dependency_keys(imported_modules(test_dir.rglob('*.py'))) if helpers else set()
    return run, (tests | {'python3-pytest'}) - run - helpers - {package}
