#!/usr/bin/env python3
"""
Compare the message payloads of two bags topic by topic; exit 0 if they are identical.

    .venv/bin/python tools/compare_bags.py BAG_A BAG_B [--ignore TOPIC ...] [--map A=B ...]

Each topic's messages are compared in the order they were recorded (one publisher per topic,
reliable QoS, so that order is the publish order): the topic sets, the counts and the CDR
bytes of every message. Receive times are not compared: they are wall-clock. Used to show
that a change of the middleware path (executor, publish order, composition) leaves what is
computed unchanged. ``--map OLD=NEW`` renames topic OLD of BAG_A before the comparison
(a bag recorded before a topic moved, e.g. ``/follower/los=/follower/secondary/los``).
"""

import argparse
import sys

from aff_recording.bag import open_bag


def payloads(path, ignore, rename=None):
    """Return ``{topic: [cdr bytes, ...]}`` of a bag, in recorded order (``rename``d)."""
    out = {}
    rename = rename or {}
    for topic, _type, _log, _pub, data in open_bag(path).raw_messages(log_time_order=False):
        topic = rename.get(topic, topic)
        if topic not in ignore:
            out.setdefault(topic, []).append(bytes(data))
    return out


def compare(a, b):
    """Return a list of human-readable differences between two payload maps (empty: same)."""
    problems = []
    for topic in sorted(set(a) | set(b)):
        if topic not in a or topic not in b:
            problems.append(f'{topic}: only in {"B" if topic not in a else "A"}')
            continue
        ma, mb = a[topic], b[topic]
        first = next((i for i, (x, y) in enumerate(zip(ma, mb)) if x != y), None)
        if first is not None:
            problems.append(f'{topic}: message {first} differs')
        elif len(ma) != len(mb):
            problems.append(f'{topic}: {len(ma)} vs {len(mb)} messages (the common part equal)')
    return problems


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('a', metavar='BAG_A')
    parser.add_argument('b', metavar='BAG_B')
    parser.add_argument('--ignore', nargs='*', default=[], metavar='TOPIC',
                        help='topics left out of the comparison')
    parser.add_argument('--map', nargs='*', default=[], metavar='OLD=NEW',
                        help="rename BAG_A's topic OLD to NEW before comparing")
    args = parser.parse_args(argv)
    rename = dict(item.split('=', 1) for item in args.map)
    a = payloads(args.a, set(args.ignore), rename)
    b = payloads(args.b, set(args.ignore))
    problems = compare(a, b)
    for topic in sorted(a):
        print(f'{topic:32s} {len(a[topic]):7d} messages')
    for line in problems:
        print('DIFFERENT ' + line)
    print('identical payloads on every compared topic' if not problems else
          f'{len(problems)} topics differ')
    return 1 if problems else 0


if __name__ == '__main__':
    sys.exit(main())
