"""The nodes' parameter schemas (eyerobot_common.schema): generate_parameter_library's
YAML format read into the Params every node declares, the launcher checks and the
reference docs list; the shipped schema files say what each parameter is."""

from pathlib import Path

import pytest
import yaml

from eyerobot_common import schema
from eyerobot_common.parameters import Param

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = sorted(p for p in REPO.glob('eyerobot_*/eyerobot_*/*.params.yaml')
                 if p != schema.SHARED)
CHOICES = ('a', 'b')


def names():
    return ('x', 'y')


def _load(tmp_path, entries: dict) -> tuple[Param, ...]:
    path = tmp_path / 'node.params.yaml'
    path.write_text(yaml.safe_dump({'node': entries}, sort_keys=False))
    return schema.load(path)


def test_each_validator_becomes_the_params_range_choices_or_lengths(tmp_path):
    rate, gain, ratio, offset, centre, kind, law = _load(tmp_path, {
        'rate': {'type': 'double', 'default_value': 1000, 'unit': 'Hz', 'read_only': True,
                 'description': 'steps a second', 'validation': {'bounds<>': [1, 1e5]}},
        'gain': {'type': 'double', 'default_value': 0.5, 'unit': '1/s',
                 'validation': {'gt<>': [0.0], 'lt_eq<>': [10.0]}},
        'ratio': {'type': 'int', 'default_value': 3, 'unit': '1',
                  'validation': {'gt_eq<>': [1]}},
        'offset': {'type': 'double_array', 'default_value': [0.0, 0.0, 0.0], 'unit': 'm',
                   'validation': {'element_bounds<>': [-0.01, 0.01], 'fixed_size<>': [3]}},
        'centre': {'type': 'double_array', 'default_value': [0.0],
                   'validation': {'eyerobot::size_one_of<>': [[1, 3]]}},
        'kind': {'type': 'string', 'default_value': 'a',
                 'validation': {'eyerobot::one_of_from<>': [f'{__name__}:CHOICES']}},
        'law': {'type': 'string', 'default_value': 'x',
                'validation': {'eyerobot::one_of_from<>': [f'{__name__}:names']}},
    })
    assert rate == Param('rate', 1000.0, 'steps a second', 'Hz', 1.0, 100000.0,
                         read_only=True)
    assert (gain.low, gain.high, gain.low_open, gain.read_only) == (0.0, 10.0, True, False)
    assert (ratio.low, ratio.high) == (1, None) and isinstance(ratio.default, int)
    assert (offset.low, offset.high, offset.lengths) == (-0.01, 0.01, (3,))
    assert centre.lengths == (1, 3)
    assert kind.options == CHOICES
    assert law.options == ('x', 'y') and callable(law.choices)  # asked each time
    with pytest.raises(ValueError, match=r'parameter gain:=0.0 refused: out of range'):
        gain.check(0.0)


def test_a_shared_entry_is_written_once_and_may_take_its_own_description_and_default(
        tmp_path):
    seed, = _load(tmp_path, {'drop_seed': {'shared': 'drop_seed', 'default_value': 7,
                                           'description': 'seed of the deltas dropped'}})
    base = schema.param('drop_seed', yaml.safe_load(schema.SHARED.read_text())['shared'][
        'drop_seed'])
    assert (seed.default, seed.description) == (7, 'seed of the deltas dropped')
    assert (seed.low, seed.high, seed.unit) == (base.low, base.high, base.unit)


@pytest.mark.parametrize('entry, words', [
    ({'type': 'float', 'default_value': 1.0}, "type 'float'"),
    ({'type': 'double'}, 'no default_value'),
    ({'type': 'double', 'default_value': 1.0, 'units': 'm'}, "unknown fields ['units']"),
    ({'type': 'double', 'default_value': 1.0, 'validation': {'multiple_of<>': [2]}},
     "validator 'multiple_of<>' is not one this loader knows"),
    ({'type': 'double', 'default_value': 1.0, 'validation': {'fixed_size<>': [3]}},
     'fixed_size<> is not for a double'),
    ({'shared': 'nothing'}, "no shared entry 'nothing'"),
    ({'type': 'string', 'default_value': 'a',
      'validation': {'eyerobot::one_of_from<>': [f'{__name__}:SCHEMAS']}},
     'neither a tuple of strings nor a function'),
])
def test_a_schema_entry_that_does_not_say_what_a_parameter_is_is_refused(tmp_path, entry,
                                                                        words):
    with pytest.raises(schema.SchemaError, match='node.params.yaml: node.x') as refused:
        _load(tmp_path, {'x': entry})
    assert words in str(refused.value)


def test_a_default_outside_its_own_range_is_the_schemas_mistake(tmp_path):
    with pytest.raises(AssertionError, match='default of x: out of range'):
        _load(tmp_path, {'x': {'type': 'int', 'default_value': 0,
                               'validation': {'bounds<>': [1, 5]}}})


def test_every_node_has_a_schema_file_named_for_it():
    assert [p.name for p in SCHEMAS] == sorted(f'{node}.params.yaml' for node in (
        'controller', 'delta', 'foxglove_bridge', 'panel', 'planner', 'recorder', 'sim',
        'viz'))


@pytest.mark.parametrize('path', SCHEMAS, ids=lambda p: p.name)
def test_each_parameter_says_what_it_is_its_unit_and_whether_it_changes_at_run_time(path):
    node, = yaml.safe_load(path.read_text())
    assert path.name == f'{node}.params.yaml'
    for param in schema.load(path):
        assert param.description, param.name
        if param.numeric:
            assert param.unit, f'{path.name}: {param.name} has no unit'
    for name, entry in yaml.safe_load(path.read_text())[node].items():
        assert 'read_only' in entry or 'shared' in entry, f'{path.name}: {name}'
