"""
The composed mode's process (``aff-sitl run --processes one``): several nodes, one executor.

    python -m aff_bringup.container MODULE --ros-args RULES... --params-file FILE --
        MODULE --ros-args ... --   (one command line; a group per node)

Each ``MODULE`` is a node module of :mod:`aff_bringup.graph` (``aff_sim.plant_node``); its
node class (the one :class:`~aff_common.ros.simnode.SimNode` subclass it defines) is built
with the ``--ros-args`` that follow, exactly those that ``python -m MODULE`` would get in
its own process: name, namespace, remappings and parameter file. The nodes ignore the
process's global arguments, so each sees only its own rules. They stay separate rclpy
nodes talking over topics, as in a ROS 2 component container; they share the process and
one EventsExecutor (:func:`aff_common.ros.simnode.run_nodes`).

It lives in aff_bringup, the one package that may import every node package; the generic
part (spin several nodes, the exit codes) is next to ``run_node`` in aff_common.
"""

import importlib
import sys

from aff_common.ros.simnode import run_nodes, SimNode


def parse_command(argv):
    """
    Return ``[(module, ros_args), ...]`` from the container's command line.

    ``ros_args`` is the list after ``--ros-args`` up to ``--`` (or the end), without both.
    """
    nodes = []
    i = 0
    while i < len(argv):
        module = argv[i]
        if module.startswith('-') or i + 1 >= len(argv) or argv[i + 1] != '--ros-args':
            raise ValueError(f'expected "MODULE --ros-args ...", got {argv[i:i + 2]}')
        end = argv.index('--', i + 2) if '--' in argv[i + 2:] else len(argv)
        nodes.append((module, argv[i + 2:end]))
        i = end + 1
    if not nodes:
        raise ValueError('no node given')
    return nodes


def node_class(module_name):
    """Return the SimNode subclass that node module ``module_name`` defines."""
    module = importlib.import_module(module_name)
    classes = [c for c in vars(module).values() if isinstance(c, type)
               and issubclass(c, SimNode) and c.__module__ == module.__name__]
    if len(classes) != 1:
        raise ValueError(f'{module_name} defines {len(classes)} node classes, not one')
    return classes[0]


def full_name(ros_args):
    """Return the node's full name from its ``__ns``/``__node`` rules (for error lines)."""
    rules = dict(a.split(':=', 1) for a in ros_args if ':=' in a)
    return rules.get('__ns', '/').rstrip('/') + '/' + rules.get('__node', '?')


def main(argv=None):
    """Build every node of the command line and spin them together; exit as run_node."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        plan = parse_command(argv)
    except ValueError as exc:
        print(f'error: container: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
    factories = []
    for module, ros_args in plan:
        cls = node_class(module)
        cli = ['--ros-args', *ros_args]
        factories.append((full_name(ros_args), lambda cls=cls, cli=cli: cls(
            cli_args=cli, use_global_arguments=False)))
    # The process's own arguments hold no rules: every node's are its cli_args.
    raise SystemExit(run_nodes(factories, args=['aff_container']))


if __name__ == '__main__':
    main()
