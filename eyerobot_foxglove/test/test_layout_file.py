"""The layout file in the repository is the one the layout module builds, and every topic,
field and service it names is the graph's."""

import json
import re
from pathlib import Path

from eyerobot_common import graph
from eyerobot_common.messages import message_class
from eyerobot_foxglove.layout import layout_json

FILE = Path(__file__).resolve().parents[1] / 'layouts' / 'eyerobot.json'


def _strings(value):
    if isinstance(value, dict):
        for k, v in value.items():
            yield k
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)
    elif isinstance(value, str):
        yield value


def test_the_file_is_what_the_module_builds():
    assert FILE.read_text(encoding='utf-8') == layout_json(), \
        'regenerate: .venv/bin/python -m eyerobot_foxglove.layout > ' \
        'eyerobot_foxglove/layouts/eyerobot.json'


def test_every_name_in_the_layout_is_the_graphs():
    topics = {spec.name: spec for spec in graph.TOPICS}
    services = {spec.name for spec in graph.SERVICES}
    named = [s for s in _strings(json.loads(FILE.read_text(encoding='utf-8')))
             if s.startswith('/')]
    assert named
    for text in named:
        topic, _, path = text.partition('.')
        assert topic in topics or topic in services, text
        if path:  # a message path: each field exists in the topic's type
            cls = message_class(topics[topic].type)
            for field in re.split(r'\.', path):
                fields = cls.get_fields_and_field_types()
                assert field in fields, text
                kind = fields[field]
                if '/' in kind:
                    cls = message_class(kind.replace('/', '/msg/', 1)
                                        if kind.count('/') == 1 else kind)
