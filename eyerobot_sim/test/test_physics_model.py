"""The physics model file: every number with its unit and source, checked on load."""

import copy

import pytest
import yaml

from eyerobot_sim.physics_model import (
    DEFAULT_PHYSICS_FILE,
    PhysicsFileError,
    load_physics,
    physics_from_dict,
)

DATA = yaml.safe_load(DEFAULT_PHYSICS_FILE.read_text(encoding='utf-8'))


def test_every_entry_of_the_default_file_has_a_unit_and_a_source():
    for section in DATA.values():
        for entry in section.values():
            assert entry['unit'] and entry['source'].strip()
    physics = load_physics()
    assert physics.piezo.step_m == 1e-6 and physics.trocar_stiffness_npm == 100.0


@pytest.mark.parametrize('change, words', [
    (('piezo', 'step', 'unit', 'um'), 'piezo.step must be given in m, not um'),
    (('trocar', 'lateral_stiffness', 'source', ' '), 'needs a source'),
    (('needle', 'youngs_modulus', 'value', -1.0), 'needle.youngs_modulus = -1.0 Pa is not in'),
    (('piezo', 'fine_range', 'value', 0.5e-6), 'fine_range must be at least the largest'),
    (('piezo', 'holding_force', 'value', 3.0), 'holding_force cannot exceed'),
    (('needle', 'inner_diameter', 'value', 0.5e-3), 'inner_diameter must be below'),
])
def test_a_bad_entry_is_refused_naming_it(change, words):
    section, key, field, value = change
    data = copy.deepcopy(DATA)
    data[section][key][field] = value
    with pytest.raises(PhysicsFileError, match=words):
        physics_from_dict(data, 'test.yaml')


def test_a_missing_entry_or_file_is_refused(tmp_path):
    data = copy.deepcopy(DATA)
    del data['piezo']['slip_speed']
    with pytest.raises(PhysicsFileError, match='piezo.slip_speed needs value, unit and source'):
        physics_from_dict(data)
    with pytest.raises(PhysicsFileError, match='cannot read'):
        load_physics(tmp_path / 'none.yaml')
    (tmp_path / 'bad.yaml').write_text('piezo: [1, 2', encoding='utf-8')
    with pytest.raises(PhysicsFileError, match='not valid YAML'):
        load_physics(tmp_path / 'bad.yaml')
