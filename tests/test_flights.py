"""
The session's flights (tests/conftest.py): fixture runs flown ahead of the tests, in order.

The commands here are stand-ins for ``aff-sitl`` that wait for a file the test writes, so
every step is a state, not a time.
"""

import subprocess
import sys

import pytest

import conftest

WAIT_FOR = ('import os, sys, time\n'
            'while not os.path.exists(sys.argv[1]): time.sleep(0.02)\n'
            'print("flew", sys.argv[2])\n')


@pytest.fixture
def flights(tmp_path, tmp_path_factory, monkeypatch):
    """Three declared flights whose commands end when ``release(name)`` is called."""
    monkeypatch.setattr(conftest, 'AFF_SITL', [sys.executable, '-c', WAIT_FOR])
    declared = {name: conftest.Flight(name, lambda tmp, n=name: [tmp_path / n, n], 60)
                for name in 'abc'}
    return declared, lambda name: (tmp_path / name).write_text('')


def test_flights_fly_in_order_with_one_ahead_and_the_awaited_one_at_once(flights,
                                                                         tmp_path_factory):
    f, release = flights
    pool = conftest._Flights(tmp_path_factory, 1, [f['a'], f['b'], f['c']])
    try:
        assert [x.name for x in pool.running] == ['a'] and f['b'].proc is None
        release('a')
        f['a'].finished.wait(60)
        assert [x.name for x in pool.running] == ['b']   # the next one, as soon as a ended
        release('c')
        done = pool.result(f['c'])                        # a test waits: c flies at once
        assert (done.returncode, done.stdout) == (0, 'flew c\n')
        assert f['c'].tmp.name.startswith('c') and f['c'].tmp.is_dir()
        assert pool.result(f['a']).stdout == 'flew a\n'   # flown once, read again
        assert [x.name for x in pool.running] == ['b']
    finally:
        pool.stop()
    assert f['b'].proc.returncode == -9 and pool.queue == []


def test_without_flights_ahead_each_flies_when_it_is_read(flights, tmp_path_factory):
    f, release = flights
    pool = conftest._Flights(tmp_path_factory, 0, [f['a'], f['b']])
    assert pool.running == [] and f['a'].proc is None
    release('b')
    assert pool.result(f['b']).stdout == 'flew b\n'
    assert f['a'].proc is None and pool.running == []


def test_a_flight_that_overruns_its_timeout_fails_the_test_that_reads_it(flights,
                                                                          tmp_path_factory):
    f, _ = flights
    f['a'].timeout = 0.5   # never released
    pool = conftest._Flights(tmp_path_factory, 1, [f['a']])
    with pytest.raises(subprocess.TimeoutExpired):
        pool.result(f['a'])
    assert f['a'].proc.returncode == -9


class _Item:
    def __init__(self, path, fixturenames, params=None):
        self.path, self.fixturenames = path, fixturenames
        if params is not None:
            self.callspec = type('CallSpec', (), {'params': params})


def test_a_flight_is_read_by_its_modules_tests_that_name_it():
    flown = conftest.Flight('demo', lambda tmp: [], 60)
    module = flown.path   # the module of the build function: this one
    assert module == __file__
    assert flown.read_by(_Item(module, ['demo', 'tmp_path']))
    assert flown.read_by(_Item(module, ['run', 'request'], {'run': 'demo'}))
    assert not flown.read_by(_Item(module, ['run', 'request'], {'run': 'other'}))
    assert not flown.read_by(_Item('/elsewhere/test_x.py', ['demo']))
