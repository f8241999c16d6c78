"""
The largest formation a file may hold, nine followers (formation.MAX_FOLLOWERS), as one graph.

A string of nine composed is 64 nodes in one container beside the recorder: it must connect
(every node's readiness reaching the orchestrator, 65 of them at once when it discovers
the container late) and fly its 10 s, every follower recorded tick for tick.
"""

import json

import pytest

from conftest import aff_sitl

from aff_bringup import formation, graph
from aff_recording import bag

pytestmark = [pytest.mark.graph, pytest.mark.timeout(900)]

DURATION = 10.0
COUNT = formation.MAX_FOLLOWERS


def test_a_string_of_nine_connects_and_flies(tmp_path):
    path = tmp_path / 'string9.yaml'
    path.write_text('topology: string\nfollowers:\n' + ''.join(
        f'  - {{initial_north: {-30.48 * k:.2f}, initial_east: 0.0}}\n'
        for k in range(1, COUNT + 1)))
    out = tmp_path / 'run'
    done = aff_sitl('run', '--formation', path, '--duration', DURATION, '--processes', 'one',
                    '--no-plot', '--out', out)
    assert done.returncode == 0, done.stderr
    nodes = len(graph.formation_nodes(COUNT)) + 1  # and the recorder
    assert f'{nodes} nodes in 2 processes' in done.stdout
    namespaces = graph.follower_namespaces(COUNT)
    with open(out / 'summary.json', encoding='utf-8') as f:
        report = json.load(f)
    assert list(report['followers']) == namespaces
    assert set(report['exit_codes'].values()) == {0}
    counts = bag.message_counts(str(out))
    for ns in namespaces:
        assert counts[ns + '/odom'] == round(DURATION * 100) + 1, ns
        assert counts[ns + '/secondary/guidance/state'] == round(DURATION * 50) + 1, ns
    assert counts['/clock'] == round(DURATION * 100) + 1
