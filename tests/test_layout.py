"""The layout holds: one home per concern, imports one way, names and QoS from one table.

Read from the source (ast), so a new module that breaks a rule fails here, not in review.
docs/architecture.md states the rules these tests check.
"""

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from package_imports import PYTHON_PACKAGES, REPO, imported_modules, package_dependencies

from eyerobot_common import graph
from eyerobot_common.status import EVENT_NAMES, FAULT_NAMES, SOURCE_NAMES, STATE_NAMES
from eyerobot_control.codes import FAULT_TEXTS, Event, Fault, Source, State

E2E = False  # it reads the sources only: make test-fast runs it
ROS_PREFIXES = ('rclpy', 'rcl_', 'rmw', 'rosidl', '_msgs', '_srvs', 'eyerobot_msgs',
                'builtin_interfaces')
# Of our packages, what each may import (besides eyerobot_msgs): the pure cores at the
# bottom, the shared glue above them, the node packages, orchestration on top.
MAY_IMPORT = {
    'eyerobot_kinematics': set(),
    'eyerobot_common': {'eyerobot_kinematics'},
    'eyerobot_planner': {'eyerobot_kinematics', 'eyerobot_common'},
    'eyerobot_sim': {'eyerobot_kinematics', 'eyerobot_common'},
    'eyerobot_control': {'eyerobot_kinematics', 'eyerobot_common', 'eyerobot_planner'},
    'eyerobot_recording': {'eyerobot_kinematics', 'eyerobot_common'},
    'eyerobot_viz': {'eyerobot_kinematics', 'eyerobot_common', 'eyerobot_sim'},
    'eyerobot_foxglove': {'eyerobot_kinematics', 'eyerobot_common'},
    'eyerobot_panel': {'eyerobot_kinematics', 'eyerobot_common'},
    'eyerobot_bringup': set(PYTHON_PACKAGES) - {'eyerobot_bringup'},
}
# The one module of another node package a node package may use: the pure entry plan.
ALLOWED_CROSS_MODULES = {'eyerobot_control': {'eyerobot_planner.entry'},
                         # the views: the robot's URDF and the scene's meshes and colours
                         'eyerobot_viz': {'eyerobot_sim.urdf', 'eyerobot_sim.world'}}
# The pure cores: no ROS, nothing of ours above the kinematics but the shared glue's one
# pure module, the parameters and their schema files (itself a pure core).
PURE_GLUE = 'eyerobot_common.schema'
PURE_CORES = [
    'eyerobot_common/eyerobot_common/schema.py',
    'eyerobot_planner/eyerobot_planner/shapes.py',
    'eyerobot_planner/eyerobot_planner/placement.py',
    'eyerobot_planner/eyerobot_planner/entry.py',
    'eyerobot_sim/eyerobot_sim/simulator.py',
    'eyerobot_sim/eyerobot_sim/world.py',
    'eyerobot_sim/eyerobot_sim/urdf.py',
    'eyerobot_sim/eyerobot_sim/render.py',
    'eyerobot_sim/eyerobot_sim/physics_model.py',
    'eyerobot_sim/eyerobot_sim/bullet.py',
    'eyerobot_panel/eyerobot_panel/protocol.py',
    'eyerobot_sim/eyerobot_sim/piezo.py',
    'eyerobot_sim/eyerobot_sim/needle.py',
    'eyerobot_control/eyerobot_control/control.py',
    'eyerobot_control/eyerobot_control/codes.py',
    'eyerobot_control/eyerobot_control/config.py',
    'eyerobot_control/eyerobot_control/supervisor.py',
    'eyerobot_control/eyerobot_control/watches.py',
    'eyerobot_control/eyerobot_control/shaping.py',
    'eyerobot_control/eyerobot_control/pacing.py',
    'eyerobot_control/eyerobot_control/deltas.py',
    'eyerobot_recording/eyerobot_recording/play.py',
]
SOURCE_DIRS = [*PYTHON_PACKAGES, 'tests', 'bench']


def _python_files(*folders):
    for folder in folders:
        yield from sorted((REPO / folder).rglob('*.py'))


def _imports_with_modules(path: Path):
    """(full module name, line) of every absolute import in the file."""
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module, node.lineno
            for alias in node.names:  # `from pkg import module`
                yield f'{node.module}.{alias.name}', node.lineno


def _depends(package: str, tag: str) -> set[str]:
    root = ET.parse(REPO / package / 'package.xml').getroot()
    return {element.text for element in root.findall(tag)}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_lists_exactly_what_the_package_imports(package):
    run, test = package_dependencies(package)
    assert _depends(package, 'exec_depend') == run
    assert _depends(package, 'test_depend') == test


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_imports_run_one_way(package):
    ours = {m for m in imported_modules((REPO / package / package).rglob('*.py'))
            if m.startswith('eyerobot_') and m not in (package, 'eyerobot_msgs')}
    assert ours <= MAY_IMPORT[package], f'{package} imports {sorted(ours - MAY_IMPORT[package])}'


NODE_PACKAGES = ['eyerobot_planner', 'eyerobot_sim', 'eyerobot_control', 'eyerobot_recording',
                 'eyerobot_viz', 'eyerobot_foxglove', 'eyerobot_panel']


@pytest.mark.parametrize('package', NODE_PACKAGES)
def test_node_packages_use_no_node_module_of_another(package):
    allowed = ALLOWED_CROSS_MODULES.get(package, set())
    others = set(NODE_PACKAGES) - {package}
    for path in _python_files(f'{package}/{package}'):
        for module, line in _imports_with_modules(path):
            top = module.split('.')[0]
            if top in others and module != top:
                assert any(module == a or module.startswith(a + '.') for a in allowed), \
                    f'{path.relative_to(REPO)}:{line} imports {module}'


@pytest.mark.parametrize('core', PURE_CORES)
def test_pure_cores_import_no_ros(core):
    modules = imported_modules([REPO / core])
    ros = sorted(m for m in modules if m.startswith(ROS_PREFIXES) or m.endswith(ROS_PREFIXES))
    # Of the shared glue only its pure module, the parameter schemas.
    ros += sorted(m for m, _ in _imports_with_modules(REPO / core)
                  if m.split('.')[0] == 'eyerobot_common' and
                  not m.startswith(f'{PURE_GLUE}.') and m != PURE_GLUE)
    assert ros == [], f'{core} imports {ros}'


def test_no_private_module_of_another_package_is_imported():
    for path in _python_files(*SOURCE_DIRS):
        package = path.relative_to(REPO).parts[0]
        for module, line in _imports_with_modules(path):
            parts = module.split('.')
            if parts[0].startswith('eyerobot_') and parts[0] != package and \
                    any(part.startswith('_') for part in parts[1:]):
                raise AssertionError(f'{path.relative_to(REPO)}:{line} imports {module}')


def test_topic_and_service_names_are_written_only_in_the_graph_table():
    names = {spec.name for spec in (*graph.TOPICS, *graph.SERVICES)}
    relative = {spec.relative_name for spec in (*graph.TOPICS, *graph.SERVICES)
                if '/' in spec.relative_name}  # 'controller/status', not plain words
    table = REPO / 'eyerobot_common' / 'eyerobot_common' / 'graph.py'
    found = []
    for path in _python_files(*SOURCE_DIRS):
        if path == table:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                text = node.value
                if text in names or text in relative or text.startswith(graph.NAMESPACE + '/'):
                    found.append(f'{path.relative_to(REPO)}:{node.lineno} {text!r}')
    assert found == []


def test_the_controller_status_codes_are_the_messages():
    assert {s.value: s.name for s in State} == STATE_NAMES
    assert {e.value: e.name for e in Event} == EVENT_NAMES
    assert {s.value: s.name for s in Source} == SOURCE_NAMES
    assert {f.value: f.name for f in Fault} == FAULT_NAMES
    assert set(FAULT_TEXTS) == set(Fault)  # a line of text for each code


def test_the_architecture_names_the_controller_core_s_modules():
    """Each pure core of eyerobot_control is named in its package's row of the table and
    in the rule that the pure cores import no ROS."""
    text = (REPO / 'docs' / 'architecture.md').read_text(encoding='utf-8')
    row = re.search(r'^\| `eyerobot_control` \|.*$', text, re.M)
    rule = re.search(r'^- The pure cores import no ROS.*?(?=^- )', text, re.M | re.S)
    assert row and rule
    for core in PURE_CORES:
        name = f'`{Path(core).stem}`'
        if core.startswith('eyerobot_control/'):
            assert name in row.group(0), f"eyerobot_control's row leaves out {name}"
            assert name in rule.group(0), f'the pure cores leave out {name}'


def test_architecture_doc_shows_every_topic_and_service_of_the_table():
    text = (REPO / 'docs' / 'architecture.md').read_text(encoding='utf-8')
    rows = {}
    for line in text.splitlines():
        cells = [c.strip().strip('`') for c in line.strip().strip('|').split('|')]
        if line.startswith('|') and len(cells) >= 3:
            rows[cells[0]] = cells
    for spec in graph.TOPICS:
        row = rows.get(spec.relative_name)
        assert row, f'docs/architecture.md has no row for {spec.relative_name}'
        assert row[1] == spec.type.replace('/msg/', '/'), row
        assert graph.qos_text(spec) in row, row
    for spec in graph.SERVICES:
        row = rows.get(spec.relative_name)
        assert row and row[1] == spec.type.replace('/srv/', '/'), row


def test_readme_points_to_the_architecture_and_names_no_missing_doc():
    readme = (REPO / 'README.md').read_text(encoding='utf-8')
    assert 'docs/architecture.md' in readme
    for doc in set(re.findall(r'[\w./-]+\.md', readme)):  # a bare name may be in docs/
        assert (REPO / doc).exists() or (REPO / 'docs' / doc).exists(), \
            f'README names {doc}, which is not in the repository'


def test_no_two_test_files_share_a_name():
    # The test folders have no __init__.py: pytest imports each test file by its base
    # name, and a second file of the same name anywhere is an import error for the whole
    # suite ("import file mismatch"; a fresh-clone CI failed so on test_faults.py).
    seen = {}
    for path in sorted(REPO.rglob('test_*.py')):
        if any(part in ('.venv', 'build', 'node_modules') or part.startswith('.')
               for part in path.relative_to(REPO).parts):
            continue
        assert path.name not in seen, f'{path} and {seen[path.name]}'
        seen[path.name] = path
    assert len(seen) > 50
