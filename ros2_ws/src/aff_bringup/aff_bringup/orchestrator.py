"""
The orchestrator of a run: starts the graph, watches it, stops it, and summarises.

One run = one ROS domain of its own (a free ``ROS_DOMAIN_ID``, held by a lock file so
that parallel runs never share one), DDS discovery on loopback unless the user set
``ROS_AUTOMATIC_DISCOVERY_RANGE``, one OS process per node started with standard
``--ros-args`` (its name, namespace and remappings from :mod:`aff_bringup.graph`, and
``--params-file``), the recorder first; or, with ``processes='one'``, the same nodes in
one container process (:mod:`aff_bringup.container`) beside the recorder's. The clock
starts when every node has reported its publishers matched (``/sim/ready``). The run
ends when the recorder has drained the plant's 'finished' and closed the bag, on Ctrl-C,
or when a node dies; in every case the nodes get SIGINT, then SIGTERM, then SIGKILL, the
recorder last, so the bag is finalised, and no process is left behind.
"""

import contextlib
import ctypes
import json
import os
import signal
import subprocess
import sys
import threading
import time

import yaml

from aff_common.ros.domain import DomainLease, DomainUnavailable, run_environment
from aff_recording.bag import DISK_FULL_EXIT

from . import graph

READY_TIMEOUT_S = 60.0
BUILD_S_PER_NODE = 1.0
"""The start waits this much longer per node of its largest process (they are built in turn)."""
STALL_TIMEOUT_S = 60.0
GRACE_S = (5.0, 3.0)  # after SIGINT, after SIGTERM; then SIGKILL
_PR_SET_PDEATHSIG = 1


def patience():
    """
    Return the factor by which this process's wall-clock limits grow at its nice value.

    Beside runs at nice 0, a run started with ``nice -n N`` gets about 1.25**N times less of
    a busy machine (the kernel's weight per nice step), so its start-up, stalls and shutdown
    take that much longer; the limits above grow alike (nice 10: 9.3 times).
    """
    return 1.25 ** max(0, os.nice(0))


class RunFailed(Exception):
    """The run could not complete (a node died, start-up timed out, the graph stalled)."""


class DiskFull(RunFailed):
    """The output disk filled (ENOSPC, EDQUOT): the recorder stopped and kept what fitted."""


def recorder_disk_full(proc, out_dir):
    """Return the DiskFull of a recorder that exited for a full disk, with its one line."""
    lines = [line.strip() for line in proc.tail(5).splitlines()]
    said = [line.split(' ', 1)[1] for line in lines if line.startswith('recorder: disk full')]
    return DiskFull(said[-1] if said else
                    f'disk full (ENOSPC or EDQUOT) writing the bag in {out_dir}')


def session_child(signum):
    """
    Return a ``preexec_fn`` for Popen of a child in a session of its own.

    It runs in the child before exec. The child gets ``signum`` when its parent dies, so if
    the parent is killed the kernel stops the child too. And it keeps its parent's priority:
    Linux schedules each session as a group (autogroup) with a nice value of its own, 0 for
    a new one, so without this ``nice aff-sitl run`` would leave every node at full priority.
    """
    def preexec():
        try:
            ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signum)
        except OSError:
            pass
        nice = os.nice(0)
        if nice > 0:
            try:
                with open('/proc/self/autogroup', 'w') as f:
                    f.write(str(nice))
            except OSError:  # no autogroups: the process's own nice value is all there is
                pass
    return preexec


def lease_domain(requested=None):
    """Return a DomainLease of ``requested`` (or of a free domain); RunFailed if there is none."""
    try:
        return DomainLease(requested)
    except DomainUnavailable as exc:
        raise RunFailed(str(exc)) from None


class Process:
    """One node process (of a graph.NodeSpec), its log file, and how to stop it."""

    def __init__(self, spec, params_file, log_path, env):
        self.name = spec.key
        self.nodes = [spec.key]
        self._start([sys.executable, '-m', spec.module, '--ros-args', *spec.ros_arguments(),
                     '--params-file', params_file], log_path, env)

    def _start(self, cmd, log_path, env):
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.popen = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL,
                                      stdout=self._log, stderr=subprocess.STDOUT,
                                      start_new_session=True,
                                      preexec_fn=session_child(signal.SIGTERM))

    def poll(self):
        """Return the exit code, or None while running."""
        return self.popen.poll()

    def stop(self):
        """SIGINT, then SIGTERM, then SIGKILL (to the whole process group); return the code."""
        return stop_all([self])[0]

    def tail(self, lines=15):
        """Return the last lines of the process's output."""
        self._log.flush()
        try:
            with open(self.log_path, encoding='utf-8', errors='replace') as f:
                return ''.join(f.readlines()[-lines:])
        except OSError:
            return ''

    def counters(self):
        """Return the AFF_COUNTERS record the node printed on exit, if any."""
        records = self._records('AFF_COUNTERS ')
        return json.loads(records[0]) if records else None

    def node_counters(self):
        """Return ``{node name: AFF_COUNTERS record or None}`` of the nodes it ran."""
        return {self.name: self.counters()}

    def exit_message(self, code):
        """Say which node ended, and how (the start of RunFailed's message)."""
        return f'node {self.name!r} exited with code {code}'

    def _records(self, prefix):
        try:
            with open(self.log_path, encoding='utf-8', errors='replace') as f:
                return [line.split(' ', 1)[1] for line in f if line.startswith(prefix)]
        except OSError:
            return []


def stop_all(processes):
    """
    Stop ``processes`` (Process) together; return their exit codes.

    Each stage signals every process group still running, then waits for them all up to
    its grace: SIGINT, then SIGTERM, then SIGKILL. Together, because each process takes
    a moment to leave (its counters, rclpy's shutdown), which one after another add up.
    """
    slower = patience()
    for sig, grace in ((signal.SIGINT, GRACE_S[0] * slower),
                       (signal.SIGTERM, GRACE_S[1] * slower), (signal.SIGKILL, 5.0)):
        running = [proc for proc in processes if proc.popen.poll() is None]
        if not running:
            break
        for proc in running:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.popen.pid, sig)
        deadline = time.monotonic() + grace
        for proc in running:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.popen.wait(max(0.0, deadline - time.monotonic()))
    codes = [proc.popen.wait() for proc in processes]
    for proc in processes:
        proc._log.close()
    return codes


class Container(Process):
    """
    One process running several nodes on one executor (``--processes one``).

    The same nodes, classes, names, remappings and parameter files as their own processes
    (:mod:`aff_bringup.container`); one log, ``logs/container.log``; a counters line per
    node; a failing node is named by its ``AFF_FAILED`` line.
    """

    def __init__(self, specs, params_files, log_path, env):
        self.name = 'container'
        self.nodes = [spec.key for spec in specs]
        self._keys = {spec.fqn: spec.key for spec in specs}
        cmd = [sys.executable, '-m', 'aff_bringup.container']
        for spec, params_file in zip(specs, params_files):
            cmd += [spec.module, '--ros-args', *spec.ros_arguments(),
                    '--params-file', params_file, '--']
        self._start(cmd, log_path, env)

    def node_counters(self):
        """Return ``{node name: AFF_COUNTERS record or None}`` of every node it ran."""
        records = {}
        keys = getattr(self, '_keys', {})  # full name -> key (a formation's nodes share names)
        for line in self._records('AFF_COUNTERS '):
            with contextlib.suppress(ValueError):
                record = json.loads(line)
                records[keys.get(record.get('fqn'), record.get('node'))] = record
        return {name: records.get(name) for name in self.nodes}

    def exit_message(self, code):
        """Name the node that failed, if one said so, else the container's nodes."""
        failed = [line.strip() for line in self._records('AFF_FAILED ')]
        if failed:
            return (f'node {failed[0].rsplit("/", 1)[-1]!r} ({failed[0]}) failed in the '
                    f'container, which exited with code {code}')
        return (f'the container of nodes {", ".join(self.nodes)} exited with code {code}')


class Monitor:
    """
    The orchestrator's own ROS node: readiness, the start signal and progress.

    While it is open, Ctrl-C (SIGINT) in the main thread only sets a flag, and :meth:`spin`
    raises KeyboardInterrupt for it. Python's own handler raises it wherever the main thread
    is, also inside a ``__del__`` (rclpy's futures), where it is printed and lost: the run
    then went on to its end and exited 0.
    """

    def __init__(self):
        import rclpy
        from std_msgs.msg import String

        from aff_common.ros.qos import LATCHED_ALL_QOS, LATCHED_QOS
        self._rclpy = rclpy
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('aff_sitl_orchestrator', context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.ready = set()
        self.sim_time = 0.0
        self.finished_at = None  # wall time of the plant's 'finished' [monotonic s]
        self._string = String
        self.node.create_subscription(String, '/sim/ready',
                                      lambda m: self.ready.add(m.data), LATCHED_ALL_QOS)
        # Progress from the plant's once-per-second status, not /clock: no 100 Hz load.
        self.node.create_subscription(String, '/sim/status', self._on_status, LATCHED_QOS)
        self._start_pub = self.node.create_publisher(String, '/sim/start', LATCHED_QOS)
        self.interrupted = False
        self._sigint = None
        if threading.current_thread() is threading.main_thread():
            self._sigint = signal.signal(signal.SIGINT, self._on_sigint)

    def _on_sigint(self, *_):
        self.interrupted = True

    def _on_status(self, msg):
        word, _, value = msg.data.partition(' ')
        if word == 'running':
            self.sim_time = max(self.sim_time, float(value))
        elif word == 'finished' and self.finished_at is None:
            self.finished_at = time.monotonic()

    def spin(self, seconds):
        """Process callbacks for about ``seconds``; raise KeyboardInterrupt after a Ctrl-C."""
        self.executor.spin_once(timeout_sec=seconds)
        if self.interrupted:
            self.interrupted = False
            raise KeyboardInterrupt

    def start(self):
        """Tell the plant to start the clock."""
        self._start_pub.publish(self._string(data='start'))

    def close(self):
        """Shut the node and its context down; give Ctrl-C back to Python."""
        if self._sigint is not None:
            signal.signal(signal.SIGINT, self._sigint)
            self._sigint = None
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


class Progress:
    """Sim time and real-time factor, on one line on a terminal, every 5 s in a log."""

    def __init__(self, label, duration, stream=sys.stdout):
        self.label = label
        self.duration = duration
        self.stream = stream
        self.tty = stream.isatty()
        self._last = 0.0

    def update(self, sim_time, wall, force=False):
        """Print the progress line if it is due."""
        now = time.monotonic()
        if not force and now - self._last < (0.5 if self.tty else 5.0):
            return
        self._last = now
        rtf = sim_time / wall if wall > 0 else 0.0
        line = (f'[{self.label}] t = {sim_time:6.1f} / {self.duration:.0f} s  '
                f'real-time factor {rtf:4.1f}x')
        self.stream.write(('\r' + line) if self.tty else line + '\n')
        self.stream.flush()

    def done(self):
        """End the progress line."""
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def write_param_file(param_dir, spec, params):
    """
    Write the ROS 2 parameter file ``<param_dir>/<node name>.yaml``; return its path.

    A formation's node (its key is its full name) goes in ``<param_dir>/<its namespace>/``.

    Keyed by the node's fully-qualified name (``/follower/guidance:``, as ``ros2 param
    dump`` writes): rcl matches the key against the full name, so a bare ``guidance:``
    would silently not apply to a node in a namespace.
    """
    if spec.key != spec.name:
        param_dir = os.path.join(param_dir, *spec.namespace.strip('/').split('/'))
        os.makedirs(param_dir, exist_ok=True)
    path = os.path.join(param_dir, f'{spec.name}.yaml')
    params = {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({spec.fqn: {'ros__parameters': params}}, f, sort_keys=False)
    return path


@contextlib.contextmanager
def ros_environment(env):
    """Within the block, this process's ROS domain and discovery settings are ``env``'s."""
    keys = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTRTPS_DEFAULT_PROFILES_FILE')
    saved = {k: os.environ.get(k) for k in keys}
    for key in keys:
        os.environ[key] = env[key]
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def wait_until_ready(monitor, processes, names, timeout=None):
    """
    Spin ``monitor`` until every name in ``names`` was published on /sim/ready.

    Raises RunFailed when a process dies first or after ``timeout`` [s] (default
    READY_TIMEOUT_S and BUILD_S_PER_NODE for each node of the largest process, times
    :func:`patience`: a container of a formation's 64 nodes builds them one by one).
    """
    if timeout is None:
        most = max((len(proc.nodes) for proc in processes.values()), default=1)
        timeout = (READY_TIMEOUT_S + BUILD_S_PER_NODE * most) * patience()
    deadline = time.monotonic() + timeout
    while not monitor.ready.issuperset(names):
        check_alive(processes)
        if time.monotonic() > deadline:
            missing = ', '.join(sorted(set(names) - monitor.ready))
            raise RunFailed(f'the graph did not connect within {timeout:.0f} s; '
                            f'not ready: {missing}')
        monitor.spin(0.05)


def live_vehicles(run_config):
    """
    Return the LiveVehicle of each vehicle of ``run_config`` for the live scene.

    The leader, then each follower: its odometry, whether the helicopter model flies it, the
    vehicle its LOS sensor measures (its target) and its guidance's commanded range [m].
    """
    from aff_common.plugins import PLANTS
    from aff_common.topics import LEADER_NS, odom_topic
    from aff_guidance.guidance_node import build
    from aff_recording.live import LiveVehicle

    def name(namespace):
        return namespace.strip('/')
    vehicles = [LiveVehicle(name(LEADER_NS), odom_topic(LEADER_NS), leader=True)]
    rotor = PLANTS.get(run_config.fidelity, 'plant.fidelity').rotor_state  # drawn as a disc
    targets, ranges = {}, {}
    for spec, params in run_config.placed:
        if spec.name == 'los_sensor':
            targets[spec.vehicle] = spec.remaps['leader/odom'].rsplit('/', 1)[0]
        elif spec.name == 'guidance':
            ranges[spec.vehicle] = build(params, params.get('rate_hz', 50.0)).range_cmd
    for namespace in run_config.namespaces:
        vehicles.append(LiveVehicle(
            name(namespace), odom_topic(namespace), rotor=rotor,
            target=name(targets[namespace]), range_cmd=ranges.get(namespace)))
    return vehicles


def run_graph(run_config, out_dir, label='run', metadata=None, domain_id=None,
              stream=sys.stdout, processes='per-node', live=None):
    """
    Run the node graph of ``run_config`` with the bag in ``out_dir``.

    ``processes``: ``'per-node'`` (default) starts each node as its own process, as the
    flight computers are; ``'one'`` starts them all in one container process
    (:class:`Container`), the recorder still apart so that a crash leaves a finalised bag.

    Returns a dict with ``wall_time``, ``sim_time``, ``domain_id``, ``exit_codes`` and
    ``counters``. Raises RunFailed (after a clean shutdown, the bag finalised) when a
    node dies or the graph does not start or stalls; KeyboardInterrupt likewise; DiskFull
    (a RunFailed) when the recorder stopped on a full disk, the bag kept up to its last
    complete chunk; OSError if the run directory itself cannot be written.

    ``live``: ``(host, port)`` of the live view's server (:mod:`aff_recording.live`), which
    the recorder's process runs; None: no server.
    """
    os.makedirs(out_dir, exist_ok=True)
    param_dir = os.path.join(out_dir, 'params')
    log_dir = os.path.join(out_dir, 'logs')
    os.makedirs(param_dir, exist_ok=True)
    os.makedirs(log_dir, exist_ok=True)
    lease = lease_domain(domain_id)
    env = run_environment(lease.domain_id, log_dir)
    environment = ros_environment(env)
    environment.__enter__()

    recorder_params = {
        'output_dir': os.path.abspath(out_dir),
        'topics': [f'{t}:{ty}' for t, ty in graph.recorded_topics(
            run_config.fidelity, run_config.navigation, run_config.namespaces).items()],
        'discover_all': False,
        'metadata_json': json.dumps(metadata or {}),
        # Lockstep: the bag is complete only with every topic's last tick in it.
        'end_stamp_tolerance_s': 0.25 if run_config.time_mode == 'lockstep' else 0.0,
    }
    if live is not None:
        from aff_recording.live import config_json
        recorder_params['live'] = config_json(*live, live_vehicles(run_config))
    if run_config.time_mode == 'lockstep':  # which each node says on /sim/done
        recorder_params['done_nodes'] = [node.fqn for node, _ in run_config.placed]
    if processes not in graph.PROCESS_LAYOUTS:
        raise ValueError(f'processes={processes!r}: one of {graph.PROCESS_LAYOUTS}')
    layout, processes = processes, {}
    monitor = None
    result = {'domain_id': lease.domain_id, 'exit_codes': {}, 'counters': {}}
    marks = result['marks'] = {'run': time.monotonic()}  # the phases (aff_bringup.timing)
    failure = None
    wall_start = time.monotonic()
    try:
        monitor = Monitor()
        processes['recorder'] = Process(
            graph.RECORDER, write_param_file(param_dir, graph.RECORDER, recorder_params),
            os.path.join(log_dir, 'recorder.log'), env)
        nodes = [node for node, _ in run_config.placed]
        files = [write_param_file(param_dir, node, params)
                 for node, params in run_config.placed]
        if layout == 'one':
            processes['container'] = Container(nodes, files,
                                               os.path.join(log_dir, 'container.log'), env)
        else:
            for node, params_file in zip(nodes, files):
                log = node.key.strip('/').replace('/', '.')
                processes[node.key] = Process(node, params_file,
                                              os.path.join(log_dir, f'{log}.log'), env)
        marks['spawned'] = time.monotonic()
        # Nodes report ready by full name; the recorder (in /) by its name.
        names = [graph.RECORDER.name] + [n.fqn for n in nodes]
        try:
            wait_until_ready(monitor, processes, names)
        except RunFailed:
            if processes['recorder'].poll() == DISK_FULL_EXIT:
                raise recorder_disk_full(processes['recorder'], out_dir) from None
            raise
        shape = (f'{len(names)} processes' if layout == 'per-node' else
                 f'{len(names)} nodes in {len(processes)} processes')
        if live is not None:
            from aff_recording.live import url
            stream.write(f'[{label}] live view: {url(*live)} (Foxglove or Lichtblick: Open '
                         'connection)\n')
        stream.write(f'[{label}] graph connected ({shape}, ROS_DOMAIN_ID '
                     f'{lease.domain_id}); clock started\n')
        monitor.start()
        wall_start = marks['started'] = time.monotonic()
        progress = Progress(label, run_config.duration, stream)
        last_time, last_change = -1.0, time.monotonic()
        stall_timeout = STALL_TIMEOUT_S * patience()
        while processes['recorder'].poll() is None:
            check_alive(processes, exclude='recorder')
            monitor.spin(0.05)
            now = time.monotonic()
            if monitor.sim_time != last_time:
                last_time, last_change = monitor.sim_time, now
            elif now - last_change > stall_timeout:
                raise RunFailed(f'the graph stalled at t = {monitor.sim_time:.2f} s '
                                f'(no progress for {stall_timeout:.0f} s); see {log_dir}')
            progress.update(monitor.sim_time, now - wall_start)
        progress.update(monitor.sim_time, (monitor.finished_at or time.monotonic()) - wall_start,
                        force=True)
        progress.done()
        if processes['recorder'].poll() == DISK_FULL_EXIT:
            raise recorder_disk_full(processes['recorder'], out_dir)
        if processes['recorder'].poll() != 0:
            raise RunFailed('the recorder exited with code '
                            f'{processes["recorder"].poll()}:\n{processes["recorder"].tail()}')
    except RunFailed as exc:
        failure = exc
    finally:
        end = monitor.finished_at if monitor and monitor.finished_at else time.monotonic()
        result['wall_time'] = end - wall_start  # the simulation, without the bag drain
        result['sim_time'] = monitor.sim_time if monitor else 0.0
        # Nodes first, the recorder last: it finalises the bag with everything sent.
        nodes = [name for name in processes if name != 'recorder']
        for group in (nodes, ['recorder'] if 'recorder' in processes else []):
            for name, code in zip(group, stop_all([processes[name] for name in group])):
                for node, counters in processes[name].node_counters().items():
                    result['exit_codes'][node] = code
                    result['counters'][node] = counters
        if monitor:
            monitor.close()
        marks.update(process_marks(result['counters'], monitor))
        environment.__exit__(None, None, None)
        lease.release()
    if failure:
        raise failure
    return result


def process_marks(counters, monitor):
    """
    Return the marks of the run's phases that the processes saw, and the end of shutdown.

    ``counters`` holds each node's counters (the times it was built and ready, the
    recorder's too, on the shared monotonic clock); a node that printed none is left out.
    """
    records = [c for c in counters.values() if c]
    recorder = counters.get(graph.RECORDER.key) or {}

    def last(key):
        times = [c[key] for c in records if c.get(key) is not None]
        return max(times) if times else None
    return {'built': last('built_at'), 'ready': last('ready_at'),
            'finished': monitor.finished_at if monitor else None,
            'drained': recorder.get('drained_at'), 'closed': recorder.get('closed_at'),
            'stopped': time.monotonic()}


def check_alive(processes, exclude=None):
    """Raise RunFailed naming the first of ``processes`` ({name: Process}) that has exited."""
    for name, proc in processes.items():
        code = proc.poll()
        if name != exclude and code is not None:
            raise RunFailed(f'{proc.exit_message(code)} before the end of the run; last '
                            f'lines of its output:\n{proc.tail()}')
