"""
What a run's bag says of the follower's chain: the datalink, the LOS sensor, the navigation.

Read back from the recorded topics (ROS-free but for the message conversions):

* per datalink direction (``/follower/{downlink,uplink}/status``): samples sent, lost,
  delivered and overtaken, the loss fraction and the delivery delay measured, next to what
  the run configured (preset, rate, latency and jitter in ticks, loss probability);
* the LOS sensor (``/follower/secondary/los``): the fraction of ticks with a measurement;
* the navigation (``/follower/primary/nav/odom`` against the truth ``/follower/odom`` at the
  same stamps): RMS and maximum of the position error [m; NED, 3-D norm], the velocity
  error [m/s; NED, norm] and the attitude error [deg; the angle of the rotation between
  the two attitudes].

Each function takes the follower's namespace (``vehicle``, default ``/follower``): a
formation's followers are ``/follower_1``, ``/follower_2``, ... (docs/formations.md).
"""

import dataclasses
import math

import numpy as np

from aff_common.ros.conversions import (joint_state_reader, relative_position_from_point_cdr,
                                        stamp_ns_from_cdr, state_from_odometry_cdr)
from aff_common.topics import FOLLOWER_NS, in_namespace, LINK_STATUS, LOS, NAV, odom_topic


def topics(vehicle=FOLLOWER_NS):
    """Return the chain's topics of a follower: link status by link, LOS, navigation, truth."""
    return ({link: in_namespace(topic, vehicle) for link, topic in LINK_STATUS.items()},
            in_namespace(LOS, vehicle), in_namespace(NAV, vehicle), odom_topic(vehicle))


def _rms_max(x):
    return {'rms': float(np.sqrt(np.mean(x * x))), 'max': float(np.max(np.abs(x)))}


def _configured(values):
    """Return the link configuration of a node's recorded parameters."""
    from aff_sim.datalink import LinkParams, preset_params
    fields = {f.name for f in dataclasses.fields(LinkParams)}
    preset = values.get('preset', 'ideal')
    params = preset_params(preset, {k: v for k, v in values.items() if k in fields})
    rate = float(values.get('rate_hz', 50.0))
    return {'preset': preset, 'rate_hz': rate, 'latency_ticks': params.latency_ticks,
            'jitter_ticks': params.jitter_ticks, 'loss_probability': params.loss_probability,
            'outages_s': list(params.outages),
            'expected_latency_s': (params.latency_ticks + params.jitter_ticks / 2) / rate}


def link_statistics(source, config, vehicle=FOLLOWER_NS):
    """
    Return ``{link: statistics}`` of a follower's links in the bag (see the module doc).

    ``config`` maps that follower's node names (``downlink``, ``uplink``) to parameters.
    """
    out = {}
    for link, topic in topics(vehicle)[0].items():
        last, ages = None, []
        read = joint_state_reader(finite_only=False)
        for _, _, _, _, data in source.raw_messages([topic], log_time_order=False):
            last = read(bytes(data))
            if math.isfinite(last['age']):
                ages.append(last['age'])
        if last is None:
            continue
        sent = last['sent']
        ages = np.array(ages)
        out[link] = {
            'sent': int(sent), 'dropped': int(last['dropped']),
            'delivered': int(last['delivered']), 'stale': int(last['stale']),
            'loss_measured': last['dropped'] / sent if sent else None,
            'latency_mean_s': float(np.mean(ages)) if ages.size else None,
            'latency_max_s': float(np.max(ages)) if ages.size else None,
            'configured': _configured(config.get(link, {})),
        }
    return out


def los_availability(source, vehicle=FOLLOWER_NS):
    """Return the fraction of LOS sensor ticks with a measurement (None: no LOS topic)."""
    valid = total = 0
    for _, _, _, _, data in source.raw_messages([topics(vehicle)[1]], log_time_order=False):
        total += 1
        # The guidance's own test of a sample: no measurement is NaN (or Inf) in the point.
        valid += relative_position_from_point_cdr(bytes(data)) is not None
    return {'ticks': total, 'with_measurement': valid,
            'fraction': valid / total} if total else None


def navigation_errors(source, vehicle=FOLLOWER_NS):
    """
    Return the navigation error against truth at the same stamps (None without both topics).

    ``{'samples', 'position_m', 'velocity_mps', 'attitude_deg'}``, each of the last three
    ``{'rms', 'max'}`` of the error's magnitude (the attitude's: the angle of the rotation
    between the two attitudes); truth navigation without noise gives zeros.
    """
    _, _, nav_topic, truth_topic = topics(vehicle)
    states = {truth_topic: {}, nav_topic: {}}
    for topic, _, _, _, data in source.raw_messages(list(states), log_time_order=False):
        data = bytes(data)
        states[topic][stamp_ns_from_cdr(data)] = state_from_odometry_cdr(data)
    truth, nav = states[truth_topic], states[nav_topic]
    stamps = [t for t in sorted(set(truth) & set(nav)) if truth[t] and nav[t]]
    if not stamps:
        return None

    def arrays(states):
        return (np.array([states[t].position_ned for t in stamps]),
                np.array([states[t].velocity_ned for t in stamps]),
                np.array([states[t].quaternion for t in stamps]))
    (p_t, v_t, q_t), (p_n, v_n, q_n) = arrays(truth), arrays(nav)
    # The angle of q_t^-1 q_n from its scalar and vector parts (atan2 keeps small angles exact).
    w = np.sum(q_t * q_n, axis=1)
    vec = q_t[:, :1] * q_n[:, 1:] - q_n[:, :1] * q_t[:, 1:] - np.cross(q_t[:, 1:], q_n[:, 1:])
    angle = 2.0 * np.arctan2(np.linalg.norm(vec, axis=1), np.abs(w))
    return {'samples': len(stamps),
            'position_m': _rms_max(np.linalg.norm(p_n - p_t, axis=1)),
            'velocity_mps': _rms_max(np.linalg.norm(v_n - v_t, axis=1)),
            'attitude_deg': _rms_max(np.degrees(angle))}


def format_lines(stats):
    """Return the summary table's lines of the statistics above (a summary report)."""
    lines = []
    for link, s in (stats.get('datalink') or {}).items():
        c = s['configured']
        loss = f'{100 * s["loss_measured"]:.1f} %' if s['loss_measured'] is not None else 'n/a'
        lat = (f'{1000 * s["latency_mean_s"]:.0f} ms mean, {1000 * s["latency_max_s"]:.0f} max'
               if s['latency_mean_s'] is not None else 'none delivered')
        lines.append(f'{link + " (" + c["preset"] + ")":<35}lost {loss} (configured '
                     f'{100 * c["loss_probability"]:.1f} %), delay {lat} (configured '
                     f'{1000 * c["expected_latency_s"]:.0f} ms)')
    los = stats.get('los_availability')
    if los:
        lines.append(f'LOS availability                   {100 * los["fraction"]:6.1f} % of '
                     f'{los["ticks"]} ticks')
    nav = stats.get('navigation_error')
    if nav:
        lines.append(f'navigation error RMS (max)         position {nav["position_m"]["rms"]:.3f} '
                     f'({nav["position_m"]["max"]:.3f}) m, velocity '
                     f'{nav["velocity_mps"]["rms"]:.3f} ({nav["velocity_mps"]["max"]:.3f}) m/s, '
                     f'attitude {nav["attitude_deg"]["rms"]:.2f} '
                     f'({nav["attitude_deg"]["max"]:.2f}) deg')
    return lines
