"""
Fixtures in the launch_testing style, on top of the project's orchestrator.

launch_testing itself is not installable here (docs/ros2-environment.md), so these give the
same shape: start the graph through ``aff-sitl``, wait for it to be ready and for topics
to carry messages, assert on behaviour read back from the recorded MCAP, and after
shutdown check the exit codes and that no process of the run is left.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from aff_common.choices import PAPER_GUIDANCE_MODES

AFF_SITL = [sys.executable, '-m', 'aff_bringup.cli']
GRAPH_STARTED = 'clock started'  # the orchestrator's line once a graph flies

_running = {}  # the test being run, its fixtures' set-up included


# Flights: the runs that module fixtures read, flown ahead of the tests --------------------

FLIGHTS = []  # every Flight the test modules declared
AHEAD = 'AFF_TEST_FLIGHTS_AHEAD'  # how many flights may fly in the background (default 2)
# A flight runs at a lower CPU priority than the tests: a test's own graph (or unit test) is
# the suite's critical path and gets the cores first; the flights take the rest. At equal
# priority a formation's container and its DDS threads left a test half a core. Its nodes,
# each a session of its own, keep the priority (orchestrator.session_child).
FLIGHT_NICE = ['nice', '-n', '10']


class Flight:
    """
    One ``aff-sitl`` command (a run, a demo) whose output a module fixture reads.

    Declared by :func:`flight`; flown once per session, by the first test that reads it or
    earlier, in the background (:class:`_Flights`). The command and its checks are those of
    a fixture that runs it itself: a lockstep run gives the same bags whenever it flies.
    """

    def __init__(self, name, build, timeout):
        self.name, self.build, self.timeout = name, build, timeout
        self.path = os.path.abspath(build.__code__.co_filename)  # the declaring test module
        self.tmp = self.proc = self.done = self.error = None
        self.finished = threading.Event()
        self.started = self.ended = None  # time.monotonic() [s]
        self.awaited_s = 0.0  # how long tests waited for it

    def __call__(self):
        """Wait for the flight (flying it now if it has not started); return (tmp, done)."""
        done = _flights['pool'].result(self)
        require_graph_marker(done.stdout or '')
        assert done.returncode == 0, f'{self.name}: exit {done.returncode}\n{done.stderr[-3000:]}'
        return self.tmp, done

    def read_by(self, item):
        """Whether test ``item`` reads this flight (its fixture, or a parameter naming it)."""
        if os.path.abspath(str(item.path)) != self.path:
            return False
        params = getattr(item, 'callspec', None)
        named = params.params.values() if params else ()
        return self.name in item.fixturenames or self.name in named

    def launch(self, factory, ended):
        """Start the command in a fresh directory; call ``ended()`` when it has exited."""
        self.tmp = factory.mktemp(self.name)
        args = [str(a) for a in self.build(self.tmp)]
        self.started = time.monotonic()
        self.proc = subprocess.Popen(FLIGHT_NICE + AFF_SITL + args, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
        threading.Thread(target=self._wait, args=(args, ended), daemon=True).start()

    def _wait(self, args, ended):
        try:
            out, err = self.proc.communicate(timeout=self.timeout)
            self.done = subprocess.CompletedProcess(args, self.proc.returncode, out, err)
        except subprocess.TimeoutExpired as e:
            self.proc.kill()
            self.proc.communicate()
            self.error = e
        finally:
            self.ended = time.monotonic()
            ended(self)  # the next flight starts before a waiting test goes on
            self.finished.set()

    def kill(self):
        """Stop the command and every process of its run (the session ends early)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if self.tmp is not None:
            for pid in processes_of(self.tmp):
                os.kill(pid, signal.SIGKILL)


def flight(name, build, timeout=900):
    """
    Declare the run that the module fixture ``name`` reads; return its :class:`Flight`.

    ``build(tmp)`` writes the run's input files into the fresh directory ``tmp`` and returns
    the ``aff-sitl`` arguments (its outputs under ``tmp`` too). Calling the flight in the
    fixture returns ``(tmp, completed process)`` once the command has exited with 0.
    """
    declared = Flight(name, build, timeout)
    FLIGHTS.append(declared)
    return declared


class _Flights:
    """
    The session's flights: in the order the tests read them, ``ahead`` of them at most.

    A composed graph keeps about one core busy, and most tests leave a core idle (waiting
    for a run of their own, or a unit test): up to ``ahead`` flights fly in the background
    while the tests go on, besides the one a test waits for. They fly at a lower priority
    (:data:`FLIGHT_NICE`): they take what the tests leave.
    """

    def __init__(self, factory, ahead, queue):
        self.factory, self.ahead, self.opened = factory, ahead, time.monotonic()
        self.flown = list(queue)
        self.queue, self.running, self.awaited = list(queue), [], None
        self.lock = threading.Condition()
        with self.lock:
            self._start_ready()

    def _launch(self, f):
        f.launch(self.factory, self._ended)
        self.running.append(f)

    def _start_ready(self):
        while self.queue and sum(f is not self.awaited for f in self.running) < self.ahead:
            self._launch(self.queue.pop(0))

    def _ended(self, f):
        with self.lock:
            self.running.remove(f)
            self._start_ready()

    def result(self, f):
        """Wait for ``f`` (started now if it was not); return its completed process."""
        with self.lock:
            if f in self.queue:
                self.queue.remove(f)
            if f.proc is None:
                self._launch(f)
            self.awaited = f
            self._start_ready()  # the awaited flight is the test's own: one more may fly
        waiting_since = time.monotonic()
        f.finished.wait()
        with self.lock:
            self.awaited = None
            f.awaited_s += time.monotonic() - waiting_since
        if f.error is not None:
            raise f.error
        return f.done

    def stop(self):
        with self.lock:
            self.queue = []
            for f in list(self.running):
                f.kill()


_flights = {}  # 'pool': the session's _Flights


@pytest.hookimpl(wrapper=True)
def pytest_runtestloop(session):
    queue = []
    if not (session.config.option.collectonly or session.config.option.setupplan):
        for item in session.items:  # in the order the tests read them
            queue += [f for f in FLIGHTS if f not in queue and f.read_by(item)]
    _flights['pool'] = _Flights(session.config._tmp_path_factory,
                                int(os.environ.get(AHEAD, '2')), queue)
    try:
        return (yield)
    finally:
        _flights['pool'].stop()


def pytest_terminal_summary(terminalreporter):
    """Print when each flight flew and how long the tests waited for it (tuning the order)."""
    pool = _flights.pop('pool', None)
    flown = [f for f in (pool.flown if pool else ()) if f.ended is not None]
    if not flown:
        return
    terminalreporter.section('flights (seconds from the first test)')
    terminalreporter.line(f'{"flight":<24}{"start":>8}{"end":>8}{"wall":>8}{"waited":>8}')
    for f in flown:
        start, end = f.started - pool.opened, f.ended - pool.opened
        terminalreporter.line(f'{f.name:<24}{start:8.0f}{end:8.0f}{end - start:8.0f}'
                              f'{f.awaited_s:8.0f}')
    waited = sum(f.awaited_s for f in flown)
    terminalreporter.line(f'tests waited {waited:.0f} s for flights in all')


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _running['item'] = item
    try:
        return (yield)
    finally:
        _running.clear()


def require_graph_marker(output):
    """
    Fail the running test if ``output`` shows it flew a graph without ``@pytest.mark.graph``.

    ``make test-fast`` leaves out the tests marked graph; one that is not marked would make
    it slow without anyone noticing.
    """
    item = _running.get('item')
    if GRAPH_STARTED in output and item is not None and not item.get_closest_marker('graph'):
        pytest.fail(f'{item.nodeid} starts a whole graph: mark it @pytest.mark.graph')


def aff_sitl(*args, timeout=900, **kwargs):
    """Run ``aff-sitl ARGS`` to completion; return the CompletedProcess (text output)."""
    done = subprocess.run(AFF_SITL + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, **kwargs)
    require_graph_marker(done.stdout or '')
    return done


DEMO_MODES = PAPER_GUIDANCE_MODES  # what the demo flies, whatever plug-ins are installed


def demo_results(out, done):
    """Read a flown ``aff-sitl demo --out OUT``; return (out, completed process, summaries)."""
    summaries = {}
    for run in sorted(os.listdir(out)):  # the three modes, and the Fig. 7 chain if flown
        path = os.path.join(out, run, 'summary.json')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                summaries[run] = json.load(f)
    assert set(DEMO_MODES) <= set(summaries), sorted(summaries)
    return out, done, summaries


def bag_message_count(bag_dir):
    """Return the message count of a finalised bag, read by rosbags (an independent reader)."""
    from rosbags.rosbag2 import Reader
    with Reader(bag_dir) as reader:
        return reader.message_count


def processes_of(run_dir):
    """Return the pids of live processes whose command line mentions ``run_dir``."""
    pids = []
    needle = os.path.abspath(run_dir).encode()
    for pid in os.listdir('/proc'):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                cmdline = f.read()
            with open(f'/proc/{pid}/stat', 'rb') as f:
                state = f.read().rsplit(b')', 1)[1].split()[0]
        except OSError:
            continue
        if needle in cmdline and state != b'Z':
            pids.append(int(pid))
    return pids


class LaunchedRun:
    """``aff-sitl run`` (or ``demo``) started in the background, with ready/wait helpers."""

    def __init__(self, out_dir, *args, command='run'):
        self.out_dir = str(out_dir)
        self.proc = subprocess.Popen(
            AFF_SITL + [command, '--out', self.out_dir] + [str(a) for a in args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            text=True)
        self.stdout_lines, self.stderr_lines = [], []
        self._readers = [threading.Thread(target=self._drain, args=(stream, lines), daemon=True)
                         for stream, lines in ((self.proc.stdout, self.stdout_lines),
                                               (self.proc.stderr, self.stderr_lines))]
        for reader in self._readers:
            reader.start()
        self.domain_id = None

    @staticmethod
    def _drain(stream, lines):
        for line in stream:
            lines.append(line.rstrip('\n'))

    def wait_until_started(self, timeout=90.0, graphs=1):
        """ReadyToTest: block until ``graphs`` graphs have reported their clock started."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            started = [ln for ln in self.stdout_lines if GRAPH_STARTED in ln]
            if len(started) >= graphs:
                require_graph_marker(started[0])
                self.domain_id = int(started[0].split('ROS_DOMAIN_ID ')[1].split(')')[0])
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError('the run did not start:\n' + '\n'.join(
            self.stdout_lines + self.stderr_lines))

    def node_pid(self, node, run=''):
        """Return the pid of the process running ``node`` (of the demo's ``run``)."""
        needle = os.path.join(os.path.abspath(self.out_dir), run, 'params', f'{node}.yaml')
        for pid in processes_of(self.out_dir):
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                if needle.encode() in f.read():
                    return pid
        raise AssertionError(f'no process for node {node}')

    def interrupt(self):
        """Ctrl-C, as a user at the terminal would."""
        self.proc.send_signal(signal.SIGINT)

    def finish(self, timeout=600):
        """Wait for the orchestrator to exit; return (code, stdout, stderr)."""
        self.proc.wait(timeout)
        for reader in self._readers:
            reader.join(10)
        return (self.proc.returncode, '\n'.join(self.stdout_lines),
                '\n'.join(self.stderr_lines))

    def kill(self):
        """Clean up after a failed test."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def launch_run(tmp_path):
    """Start ``aff-sitl run`` in the background; everything is cleaned up afterwards."""
    runs = []

    def start(*args, name='run', command='run'):
        run = LaunchedRun(tmp_path / name, *args, command=command)
        runs.append(run)
        return run
    yield start
    for run in runs:
        run.kill()
        for pid in processes_of(run.out_dir):
            os.kill(pid, signal.SIGKILL)


class WaitForTopics:
    """
    launch_testing_ros.WaitForTopics in spirit: a private node that waits for messages.

    ``with WaitForTopics(domain_id, [(topic, type), ...]) as w: assert w.wait(20.0)``;
    ``w.received[topic]`` holds the first messages of each topic.
    """

    def __init__(self, domain_id, topics, keep=10):
        self.domain_id, self.topics, self.keep = domain_id, topics, keep
        self.received = {topic: [] for topic, _ in topics}

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self._rclpy = rclpy
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node('wait_for_topics', context=self.context)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic, msg_type in self.topics:
            self.node.create_subscription(
                msg_type, topic, lambda m, t=topic: self._store(t, m), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        return self

    def _store(self, topic, msg):
        if len(self.received[topic]) < self.keep:
            self.received[topic].append(msg)

    def wait(self, timeout):
        """Spin until every topic has at least one message; return True if they all did."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(self.received.values()):
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return False

    def __exit__(self, *exc):
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


# The in-process engine against a graph's bag ---------------------------------------------

RUN_CONTROL = ('/sim/status',)  # the graph's own progress lines: no engine publishes them


def engine_config(args, tmp):
    """Return the RunConfig that ``aff-sitl ARGS`` (a run) flies, resolved as it resolves it."""
    from aff_bringup import cli
    parsed = cli.build_parser().parse_args([str(a) for a in args])
    assert parsed.command == 'run', args
    config = cli.resolve_run(parsed, parsed.scenario, parsed.guidance, str(tmp))
    assert config is not None, f'aff-sitl {" ".join(map(str, args))} does not resolve'
    return config


def engine_differences(bag_dir, args, tmp):
    """
    Fly the run of ``args`` in process; return how its messages differ from the bag's.

    Every topic the graph recorded (but its run control) and every message's CDR bytes, in
    publication order, against the engine's; an empty list: the same bytes.
    """
    from aff_bringup import engine
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
    from compare_bags import compare, payloads
    flown = engine.fly(engine_config(args, tmp))
    mine = {}
    for topic, _, _, _, data in flown.bag.raw_messages(log_time_order=False):
        mine.setdefault(topic, []).append(bytes(data))
    recorded = payloads(str(bag_dir), set(RUN_CONTROL))
    return compare(recorded, mine), flown
