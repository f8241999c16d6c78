"""The parameter files shipped in each package's config/ are the schema defaults, exactly."""

import dataclasses
import importlib
import os

import pytest
import yaml

from aff_bringup import graph
from aff_bringup.runconfig import _flatten

SRC = os.path.join(os.path.dirname(__file__), '..', 'ros2_ws', 'src')


def schema_defaults(node):
    schema = importlib.import_module(node.module).SCHEMA
    values = {'rate_hz': node.default_rate_hz, 'time_mode': 'lockstep'}
    values.update({name: default for name, (default, _) in schema.scalars.items()})
    for prefix in schema.sections:
        for field in schema.section_fields(prefix):
            default = field.default
            if default is dataclasses.MISSING:
                default = field.default_factory()
            values[prefix + field.name] = default
    return values


@pytest.mark.parametrize('node', graph.NODES + graph.OPTIONAL_NODES,
                         ids=[n.name for n in graph.NODES + graph.OPTIONAL_NODES])
def test_package_parameter_file_equals_the_schema_defaults(node):
    package = node.module.split('.')[0]
    with open(os.path.join(SRC, package, 'config', f'{node.name}.yaml'),
              encoding='utf-8') as f:
        content = yaml.safe_load(f)
    assert list(content) == [node.name]
    assert _flatten(content[node.name]['ros__parameters']) == schema_defaults(node)
