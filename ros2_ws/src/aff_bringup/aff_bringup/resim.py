"""
``aff-sitl resim``: re-run chosen nodes against a recorded bag and compare their outputs.

The chosen nodes run as real node processes, in lockstep, in a ROS domain of their own,
with the configuration recorded in the bag (MCAP metadata ``config``) plus any
``--set node.param=value``. Every topic they read but do not produce themselves is
published from the bag (raw CDR, reliable, keep-all, in bag order, a bounded window of
sim time ahead of the re-run nodes); lockstep makes the result independent of pacing.
Their outputs are collected raw and compared with the recorded ones, payload by payload:
the first difference is decoded and named (topic, time, field, both values).

With overrides, or with ``out_dir``, a new bag is written: the recorded topics with the
re-run nodes' outputs replaced by the new ones, the new configuration in its metadata,
and ``resim.json``, the comparison summary (the summary metrics of both bags side by
side, e.g. how the range error changes with ``guidance.alpha``).
"""

import json
import math
import os
import shutil
import sys
import tempfile
import time

import yaml

from aff_common.config import ConfigError
from aff_common.topics import TOPIC_TYPES

from aff_recording import bag, baginput

from . import graph, orchestrator

STALL_S = 30.0
"""No new output for this long [s, wall time] ends the re-run (reported as missing)."""
QUIET_S = 10.0
"""After the last input was published, this long without output [s] ends the re-run."""
AHEAD_NS = 1_000_000_000
"""The player stays at most this far [ns of sim time] ahead of the slowest output."""
FIXED_KEYS = ('rate_hz', 'time_mode', 'use_sim_time', 'expected_subscribers',
              'los_rate_hz', 'command_rate_hz')
"""Parameters that make the recorded schedule: not changeable by --set."""


class Plan:
    """What a re-run starts, plays, collects and compares."""

    def __init__(self, nodes, params, played, outputs, consumers):
        self.nodes = nodes          # [NodeSpec] re-run
        self.params = params        # {node: {param: value}}
        self.played = played        # [topic] from the bag
        self.outputs = outputs      # [topic] produced by the re-run nodes
        self.consumers = consumers  # {topic: number of re-run nodes reading it}
        self.expected = {}          # {output topic: recorded message count}


def parse_nodes(text, specs=None):
    """
    Return the NodeSpecs of ``'guidance,autopilot'``; BadInput for an unknown name.

    ``specs`` is the recorded graph (default the one-follower graph); in a formation a
    node is named by its full name (``/follower_2/secondary/guidance``).
    """
    specs = graph.NODES if specs is None else specs
    keys = [n.key for n in specs]
    names = [n.strip() for n in text.split(',') if n.strip()]
    if not names:
        raise baginput.BadInput('--nodes: give at least one node')
    for name in names:
        if name not in keys:
            raise baginput.BadInput(f'--nodes: {name!r} is not a node of the graph; choose '
                                    'from: ' + ', '.join(keys))
    return [n for n in specs if n.key in names]


def recorded_graph(opened, config):
    """Return the NodeSpecs of the bag's graph: a formation's (its metadata) or the default."""
    record = opened.mcap_metadata().get('formation')
    if not record:
        return graph.NODES
    navigation = 'ekf' if any(key.endswith('/ekf') for key in config) else 'truth'
    return graph.formation_nodes(len(json.loads(record['namespaces'])), record['topology'],
                                 navigation)


def parse_overrides(items, nodes):
    """
    Return ``{node: {param: value}}`` from ``['node.param=value', ...]`` (YAML values).

    Raises BadInput for a bad form, a node that is not re-run, or a schedule parameter.
    Ints given for float parameters become floats, lists become tuples as in runconfig.

    """
    rerun = {n.key for n in nodes}
    overrides = {}
    for item in items or []:
        target, sep, text = item.partition('=')
        name, dot, key = target.rpartition('/')[2].partition('.')
        name = target[:len(target) - len(name + dot + key)] + name
        if not sep or not dot or not key:
            raise baginput.BadInput(f'--set {item!r}: expected node.param=value, e.g. '
                                    'guidance.alpha=0.5')
        if name not in rerun:
            raise baginput.BadInput(f'--set {item!r}: node {name!r} is not re-run (--nodes '
                                    f'{",".join(sorted(rerun))}); its outputs come from the bag')
        if key in FIXED_KEYS:
            raise baginput.BadInput(f'--set {item!r}: {key} sets the recorded schedule and '
                                    'cannot change in a re-run')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise baginput.BadInput(f'--set {item!r}: not a YAML value ({exc})') from None
        if isinstance(value, list):
            value = tuple(value)
        overrides.setdefault(name, {})[key] = value
    return overrides


def _coerce(recorded, key, value):
    old = recorded.get(key)
    if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, tuple):
        return tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value)
    return value


def make_plan(config, nodes, overrides, recorded_topics):
    """
    Build the Plan from the recorded ``config`` (``{node: params}``) and the overrides.

    A node's outputs are those of the graph table and those its recorded handshake names
    (a plant variant may publish more); the ones in ``recorded_topics`` are collected and
    compared. The handshake counts are those of the re-run: the re-run nodes that read
    an output, plus the collector. Raises BadInput for a configuration the node's own
    checks reject.

    """
    from .runconfig import _schemas
    node_outputs = {}
    for node in nodes:
        recorded = [item.partition('=')[0] for item in
                    config.get(node.key, {}).get('expected_subscribers', [])]
        node_outputs[node.key] = list(dict.fromkeys(list(node.outputs) + recorded))
    produced = {t for topics in node_outputs.values() for t in topics}
    outputs = [t for n in nodes for t in node_outputs[n.key] if t in recorded_topics]
    consumers = {}
    for node in nodes:
        for topic in node.inputs:
            consumers[topic] = consumers.get(topic, 0) + 1
    played = sorted(t for t in consumers if t not in produced)
    params = {}
    schemas = _schemas()
    for node in nodes:
        if node.key not in config:
            raise baginput.BadInput(f'the bag has no recorded configuration of {node.key}')
        values = dict(config[node.key])
        for key, value in overrides.get(node.key, {}).items():
            values[key] = _coerce(values, key, value)
        if values.get('time_mode', 'lockstep') != 'lockstep':
            raise baginput.BadInput('the bag was recorded in realtime mode; resim re-runs '
                                    'lockstep bags only (realtime is not reproducible)')
        values['expected_subscribers'] = [
            f'{t}={int(t in outputs) + consumers.get(t, 0)}' for t in node_outputs[node.key]]
        schema, build = schemas[node.name]
        check = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        try:
            schema.check_keys(check)
            build(check, values.get('rate_hz', node.default_rate_hz))
        except ConfigError as exc:
            where = '--set' if overrides.get(node.key) else 'the recorded configuration'
            raise baginput.BadInput(f'{where}: {exc}') from None
        params[node.key] = {k: list(v) if isinstance(v, tuple) else v
                             for k, v in values.items()}
    return Plan(nodes, params, played, outputs, consumers)


# --- comparison ---------------------------------------------------------------------------

def _fields(msg):
    return msg.get_fields_and_field_types() if hasattr(msg, 'get_fields_and_field_types') \
        else None


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def first_difference(a, b, path=''):
    """
    Return ``(field path, value a, value b)`` of the first difference of two messages.

    None if they are equal. Sequences are compared element by element (a length
    difference is reported on the field, with both lengths).

    """
    fields = _fields(a)
    if fields is not None:
        for name in fields:
            found = first_difference(getattr(a, name), getattr(b, name),
                                     f'{path}.{name}' if path else name)
            if found:
                return found
        return None
    if isinstance(a, (list, tuple)) or hasattr(a, 'tolist') and not isinstance(a, str):
        a, b = list(a), list(b)
        if len(a) != len(b):
            return (f'{path} (length)', len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f'{path}[{i}]')
            if found:
                return found
        return None
    return None if _same(a, b) else (path, a, b)


def _joint_name(msg, field):
    # JointState.position[i] is channel name[i]: say which signal it is.
    if field.split('[')[0] in ('position', 'velocity', 'effort') and hasattr(msg, 'name'):
        index = int(field.split('[')[1].split(']')[0])
        if index < len(msg.name):
            return msg.name[index]
    return None


def compare(recorded, rerun, types):
    """
    Compare ``{topic: [(stamp_ns, cdr)]}`` recorded vs re-run.

    Returns ``(per_topic, first)``: per topic the counts and identical payloads, and
    the first divergence over all topics (the earliest stamp) as a dict, or None.

    """
    from rclpy.serialization import deserialize_message
    per_topic, candidates = {}, []
    for topic in recorded:
        old, new = recorded[topic], sorted(rerun.get(topic, []), key=lambda m: m[0])
        first = None
        for i in range(max(len(old), len(new))):
            if i >= len(old) or i >= len(new):
                stamp = (new if i >= len(old) else old)[i][0]
                first = {'topic': topic, 't': stamp * 1e-9, 'index': i,
                         'field': 'message', 'recorded': 'present' if i < len(old) else
                         'absent', 'rerun': 'present' if i < len(new) else 'absent'}
                break
            if old[i] == new[i]:
                continue
            cls = bag.get_message_class(types[topic])
            a, b = deserialize_message(old[i][1], cls), deserialize_message(new[i][1], cls)
            found = first_difference(a, b) or ('(bytes only)', None, None)
            first = {'topic': topic, 't': min(old[i][0], new[i][0]) * 1e-9, 'index': i,
                     'field': found[0], 'recorded': found[1], 'rerun': found[2]}
            channel = _joint_name(a, found[0])
            if channel:
                first['channel'] = channel
            break
        identical = sum(1 for x, y in zip(old, new) if x == y)
        per_topic[topic] = {'recorded': len(old), 'rerun': len(new), 'identical': identical,
                            'first_divergence': first}
        if first:
            candidates.append(first)
    first = min(candidates, key=lambda d: (d['t'], d['topic'])) if candidates else None
    return per_topic, first


def format_divergence(first):
    """Return the one-paragraph report of a divergence."""
    where = f'{first["field"]}' + (f' ({first["channel"]})' if first.get('channel') else '')
    return (f'first divergence: {first["topic"]} at t = {first["t"]:.3f} s '
            f'(message {first["index"]}), field {where}: recorded {first["recorded"]!r}, '
            f're-run {first["rerun"]!r}')


# --- the re-run -----------------------------------------------------------------------------

class _Collector:
    """The re-run's player and collector, on the orchestrator's monitor node."""

    def __init__(self, monitor, plan, types):
        from aff_common.ros.qos import DATA_QOS
        node = monitor.node
        self.received = {t: [] for t in plan.outputs}
        self.last_output = time.monotonic()
        self.pubs = {t: node.create_publisher(bag.get_message_class(types[t]), t, DATA_QOS)
                     for t in plan.played}
        for topic in plan.outputs:
            node.create_subscription(bag.get_message_class(types[topic]), topic,
                                     lambda data, t=topic: self._on_output(t, data),
                                     DATA_QOS, raw=True)

    def _on_output(self, topic, data):
        stamp = bag.cdr_leading_stamp_ns(data)
        self.received[topic].append((stamp, bytes(data)))
        self.last_output = time.monotonic()

    def progress_ns(self):
        """Return the newest stamp every output topic has reached (-1 before any)."""
        return min((m[-1][0] if m else -1) for m in self.received.values())


def rerun(opened, plan, types, log_dir, stream=sys.stdout):
    """
    Start the re-run nodes, feed them the bag, collect their outputs.

    Returns ``{topic: [(stamp_ns, cdr)]}``. Raises RunFailed if a node dies or the graph
    does not connect.

    """
    param_dir = os.path.join(log_dir, 'params')
    os.makedirs(param_dir, exist_ok=True)
    lease = orchestrator.lease_domain()
    env = orchestrator.run_environment(lease.domain_id, log_dir)
    processes, monitor = {}, None
    names = [n.key for n in plan.nodes]
    ready_names = [n.fqn for n in plan.nodes]
    try:
        with orchestrator.ros_environment(env):
            monitor = orchestrator.Monitor()
            collector = _Collector(monitor, plan, types)
            for node in plan.nodes:
                path = orchestrator.write_param_file(param_dir, node, plan.params[node.key])
                log = node.key.strip('/').replace('/', '.')
                processes[node.key] = orchestrator.Process(
                    node, path, os.path.join(log_dir, f'{log}.log'), env)
            orchestrator.wait_until_ready(monitor, processes, ready_names)
            # Volatile topics: play only once each re-run reader has matched.
            deadline = time.monotonic() + orchestrator.READY_TIMEOUT_S * orchestrator.patience()
            while any(p.get_subscription_count() < plan.consumers[t]
                      for t, p in collector.pubs.items()):
                if time.monotonic() > deadline:
                    raise orchestrator.RunFailed('the re-run nodes did not subscribe to the '
                                                 'played topics')
                monitor.spin(0.05)
            stream.write(f'[resim] {", ".join(names)} connected (ROS_DOMAIN_ID '
                         f'{lease.domain_id}); playing {len(plan.played)} recorded topics\n')
            if any(n.name == 'plant' for n in plan.nodes):
                monitor.start()
            messages = opened.raw_messages(plan.played) if plan.played else iter(())
            pending = next(messages, None)
            collector.last_output = time.monotonic()
            done_playing = pending is None
            done_at = time.monotonic()
            last_report = time.monotonic()
            while True:
                orchestrator.check_alive(processes)
                horizon = collector.progress_ns() + AHEAD_NS
                while pending is not None and pending[2] <= horizon:
                    collector.pubs[pending[0]].publish(pending[4])
                    pending = next(messages, None)
                if pending is None and not done_playing:
                    done_playing, done_at = True, time.monotonic()
                monitor.spin(0.02)
                now = time.monotonic()
                if all(len(collector.received[t]) >= plan.expected[t] for t in plan.outputs):
                    break
                quiet = now - collector.last_output
                if quiet > STALL_S or (done_playing and quiet > QUIET_S
                                       and now - done_at > QUIET_S):
                    stream.write(f'[resim] no new output for {quiet:.0f} s: ending the '
                                 're-run\n')
                    break
                if now - last_report > 5.0:
                    last_report = now
                    reached = max(collector.progress_ns(), 0) * 1e-9
                    stream.write(f'[resim] t = {reached:.1f} s\n')
                    stream.flush()
            for _ in range(5):  # callbacks already queued
                monitor.spin(0.01)
            return collector.received
    finally:
        for name in list(processes):
            processes[name].stop()
        if monitor:
            monitor.close()
        lease.release()


def _write_bag(out_dir, opened, plan, received, types, metadata):
    qos = {}
    info = opened.bag_info() or {}
    for entry in info.get('topics_with_message_count', []):
        meta = entry.get('topic_metadata', {})
        qos[meta.get('name')] = meta.get('offered_qos_profiles') or []
    kept = [t for t in opened.topics() if t not in plan.outputs]
    with bag.BagWriter(out_dir, metadata=metadata) as writer:
        for topic in sorted(set(kept) | set(plan.outputs)):
            profiles = qos.get(topic) or []
            writer.add_topic(topic, types[topic], bag.qos_profiles_yaml(profiles)
                             if not isinstance(profiles, str) else profiles)
        new = sorted(((stamp, topic, data) for topic, msgs in received.items()
                      for stamp, data in msgs), key=lambda m: m[0])
        old = opened.raw_messages(kept)
        item = next(old, None)
        for stamp, topic, data in new:  # merge in time order
            while item is not None and item[2] <= stamp:
                writer.write(item[0], item[4], item[2], item[3])
                item = next(old, None)
            writer.write(topic, data, stamp, stamp)
        while item is not None:
            writer.write(item[0], item[4], item[2], item[3])
            item = next(old, None)


def _metrics(path):
    from aff_recording import summary
    try:
        report = summary.summarize(path)
    except Exception as exc:  # noqa: B902 -- a partial bag has no summary: say why
        return {'error': str(exc)}
    settled = report['settled_range_error']
    return {
        'legs_mean_range_offset_ft': report['legs_mean_range_offset_ft'],
        'settled_max_abs_range_error_ft': settled['ft']['max_abs'] if settled else None,
        'settled_rms_range_error_ft': settled['ft']['rms'] if settled else None,
        'nn_vs_leader_los_velocity_rms_ftps': report['nn_vs_leader_los_velocity_rms_ftps'],
        'final_range_ft': report['final_range_ft'],
    }


def resim(path, node_names, overrides=(), out_dir=None, command='', stream=sys.stdout):
    """
    Re-run ``node_names`` against the bag at ``path``; return the comparison summary.

    The summary holds ``identical`` (bool), ``topics`` (per output topic: counts and
    first divergence), ``first_divergence`` and, when a bag was written, ``out_dir``
    and ``metrics`` (recorded vs re-run). Raises BadInput before anything starts or is
    written; RunFailed if the re-run fails.

    """
    opened = baginput.open_input(path, (), 'resim')
    raw_config = opened.mcap_metadata().get('config')
    if not raw_config:
        raise baginput.BadInput(f'{path}: no recorded configuration (MCAP metadata '
                                '"config"); was it recorded by aff-sitl run?')
    try:
        config = {name: json.loads(text) for name, text in raw_config.items()}
    except ValueError as exc:
        raise baginput.BadInput(f'{path}: the recorded configuration is not JSON ({exc})') \
            from None
    nodes = parse_nodes(node_names, recorded_graph(opened, config))
    sets = parse_overrides(overrides, nodes)
    plan = make_plan(config, nodes, sets, set(opened.topics()))
    baginput.require_topics(opened, plan.played + plan.outputs, path, 'resim')
    counts = opened.message_counts()
    plan.expected = {t: counts.get(t, 0) for t in plan.outputs}
    if out_dir is None and sets:
        out_dir = os.path.join('runs', time.strftime('%Y%m%d-%H%M%S') + '-resim')
    if out_dir:
        baginput.check_output_dir(out_dir)
    types = opened.topics()
    for topic in plan.outputs + plan.played:
        if topic not in types:  # an output never recorded: the graph table's type
            types[topic] = TOPIC_TYPES[next(
                n for n in plan.nodes if topic in n.outputs).default_topic(topic)]

    log_dir = os.path.join(out_dir, 'logs') if out_dir else tempfile.mkdtemp(
        prefix='aff-resim-')
    os.makedirs(log_dir, exist_ok=True)
    stream.write(f'[resim] re-running {", ".join(n.name for n in nodes)} on {path}'
                 + (f' with {", ".join(overrides)}' if overrides else '') + '\n')
    wall = time.monotonic()
    received = rerun(opened, plan, types, log_dir, stream)
    wall = time.monotonic() - wall
    recorded = {t: [] for t in plan.outputs}
    for topic, _, log_ns, _, data in opened.raw_messages(plan.outputs):
        recorded[topic].append((bag.cdr_leading_stamp_ns(data), bytes(data)))
    cutoff = None
    if not opened.complete:
        # A truncated recording holds a prefix of each topic, cut at different times: compare
        # up to the time that every played input and every recorded output still reaches.
        last = {t: m[-1][0] for t, m in recorded.items() if m}
        for topic, _, log_ns, _, _ in opened.raw_messages(plan.played):
            last[topic] = max(last.get(topic, -1), log_ns)
        cutoff = min(last.values())
        for topic in recorded:
            recorded[topic] = [m for m in recorded[topic] if m[0] <= cutoff]
            received[topic] = [m for m in received[topic] if m[0] <= cutoff]
        stream.write(f'[resim] truncated bag: comparing up to t = {cutoff * 1e-9:.2f} s, '
                     'where every input and output is still recorded\n')
    per_topic, first = compare(recorded, received, types)
    result = {
        'bag': str(path), 'nodes': [n.key for n in nodes],
        'overrides': list(overrides), 'identical': first is None,
        'first_divergence': first, 'topics': per_topic, 'wall_time_s': wall,
        'truncated_bag': not opened.complete,
        'compared_until_s': None if cutoff is None else cutoff * 1e-9,
    }
    if out_dir:
        new_config = {name: json.dumps(values) for name, values in config.items()}
        for name, values in plan.params.items():
            values = dict(values)
            values['expected_subscribers'] = config[name].get('expected_subscribers', [])
            new_config[name] = json.dumps(values)
        metadata = {'config': new_config, 'aff_sitl': {
            **opened.mcap_metadata().get('aff_sitl', {}), 'command': command,
            'resim_of': os.path.abspath(str(path)), 'resim_nodes': ','.join(result['nodes']),
            'resim_overrides': ' '.join(overrides)}}
        _write_bag(out_dir, opened, plan, received, types, metadata)
        result['out_dir'] = out_dir
        result['metrics'] = {'recorded': _metrics(path), 'rerun': _metrics(out_dir)}
        with open(os.path.join(out_dir, 'resim.json'), 'w', encoding='utf-8') as f:
            json.dump(result, f, indent=2, default=str)
    else:
        shutil.rmtree(log_dir, ignore_errors=True)
    return result


def format_report(result):
    """Return the human-readable comparison."""
    lines = [f'{"output topic":<30}{"recorded":>9}{"re-run":>8}{"identical":>10}']
    for topic, c in result['topics'].items():
        lines.append(f'{topic:<30}{c["recorded"]:>9}{c["rerun"]:>8}{c["identical"]:>10}')
    if result['identical']:
        lines.append('outputs are bit-identical to the recording')
    else:
        lines.append(format_divergence(result['first_divergence']))
    metrics = result.get('metrics')
    if metrics and 'error' not in metrics['recorded'] and 'error' not in metrics['rerun']:
        lines.append(f'{"summary metric":<40}{"recorded":>10}{"re-run":>10}')
        def fmt(x):
            return f'{x:10.2f}' if isinstance(x, (int, float)) else f'{"n/a":>10}'
        for key, value in metrics['recorded'].items():
            lines.append(f'{key:<40}{fmt(value)}{fmt(metrics["rerun"][key])}')
    if result.get('out_dir'):
        lines.append(f'new bag and resim.json: {result["out_dir"]}')
    return '\n'.join(lines)
