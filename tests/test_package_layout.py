"""
Every package.xml declares what its package imports, and the packages form the intended DAG.

The sources are read, not imported (``ast``; no ROS needed): every import of each package's
modules and of its ``test/`` directory, including imports inside functions, minus the standard
library (``sys.stdlib_module_names``) and the package's own modules. ``setup.py`` is the build
script that ament_python runs and is not scanned. Modules need ``<depend>`` or
``<exec_depend>``; ``test/`` sources may also use ``<test_depend>``. A package that imports
modules by a computed name (``importlib.import_module``: the recorder and replay import
``pkg.msg`` by a topic's type name) must declare the package of every message type named in the
workspace's sources. Cycles fail twice over: among the declared workspace dependencies and among
the imports.
"""

import ast
import functools
from pathlib import Path
import re
import shutil
import sys
import xml.etree.ElementTree as ET

import pytest

SRC = Path(__file__).resolve().parent.parent / 'ros2_ws' / 'src'

# Import name -> package.xml key, where the two differ: Python libraries by their rosdep keys.
# ROS packages (rclpy, the message packages) and the workspace packages are keys by their own
# name. The bag libraries come from PyPI (pinned in requirements.lock); they get rosdep's
# naming for pip-installed packages, python3-<PyPI name>-pip.
KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'numba': 'python3-numba',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'pytest': 'python3-pytest',
    'mcap': 'python3-mcap-pip',
    'zstandard': 'python3-zstandard-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'rosbags': 'python3-rosbags-pip',
    'dask': 'python3-dask-pip',
    'distributed': 'python3-distributed-pip',
    'pyarrow': 'python3-pyarrow-pip',
    'foxglove': 'python3-foxglove-sdk-pip',
}
RUNTIME_TAGS = ('depend', 'exec_depend')
TEST_TAGS = RUNTIME_TAGS + ('test_depend',)
ALL_TAGS = TEST_TAGS + ('build_depend', 'build_export_depend')

# The intended layers: the workspace packages each one may depend on.
ALLOWED = {
    'aff_common': set(),
    'aff_sim': {'aff_common'},
    'aff_sensors': {'aff_common'},
    'aff_guidance': {'aff_common'},
    'aff_autopilot': {'aff_common', 'aff_sim'},  # its inversion model is the helicopter's
    'aff_recording': {'aff_common', 'aff_sim', 'aff_guidance'},
    'aff_bringup': {'aff_common', 'aff_sim', 'aff_sensors', 'aff_guidance', 'aff_autopilot',
                    'aff_recording'},
}
# What the orchestrator, CLI, bag, plot and summary code needs; the simulated world does not.
NOT_IN_SIM = {'aff_recording', 'aff_bringup', 'mcap', 'mcap_ros2', 'rosbags', 'matplotlib'}
MESSAGE_TYPE = re.compile(r'([a-z][a-z0-9_]*)/msg/[A-Z][A-Za-z0-9]*')


def packages(src):
    """Return the names of the workspace packages under ``src`` (each has a package.xml)."""
    return sorted(p.parent.name for p in src.glob('*/package.xml'))


def declared(src, pkg, tags):
    """Return the package.xml keys of ``pkg`` given with any of ``tags``."""
    root = ET.parse(src / pkg / 'package.xml').getroot()
    return {e.text.strip() for tag in tags for e in root.findall(tag)}


def sources(src, pkg):
    """Yield (path, is_test, parsed module) for the package's modules and its tests."""
    for sub, is_test in ((pkg, False), ('test', True)):
        for path in sorted((src / pkg / sub).rglob('*.py')):
            yield path, is_test, _parse(path.read_text(encoding='utf-8'))


@functools.lru_cache(maxsize=None)
def _parse(text):
    # The broken copies differ from the tree in one file: parse each text once.
    return ast.parse(text)


def imports(tree):
    """Yield (top-level module name, line) of every absolute import in ``tree``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split('.')[0], node.lineno
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module.split('.')[0], node.lineno


def imports_by_computed_name(tree):
    """Return True if ``tree`` calls ``import_module`` with anything but a literal."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and node.args:
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', None)
            if name == 'import_module' and not isinstance(node.args[0], ast.Constant):
                return True
    return False


def message_types(tree):
    """Yield (message package, type name, line) of every ``pkg/msg/Type`` string literal."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = MESSAGE_TYPE.fullmatch(node.value)
            if match:
                yield match.group(1), node.value, node.lineno


def find_cycle(graph):
    """Return one cycle of ``{node: set of nodes}`` as a list (first node repeated), or None."""
    state = {}

    def visit(node, path):
        state[node] = 'open'
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 'open':
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt, path + [nxt])
                if cycle:
                    return cycle
        state[node] = 'done'
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node, [node])
            if cycle:
                return cycle
    return None


def setup_keywords(path):
    """Return the literal keyword arguments of the ``setup(...)`` call in a setup.py."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    names = {t.id: n.value for n in tree.body if isinstance(n, ast.Assign)
             for t in n.targets if isinstance(t, ast.Name)}
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', None) == 'setup')
    values = {}
    for kw in call.keywords:
        value = names.get(kw.value.id, kw.value) if isinstance(kw.value, ast.Name) else kw.value
        try:
            values[kw.arg] = ast.literal_eval(value)
        except ValueError:
            pass  # computed (find_packages(), glob()): not compared
    return values


def problems(src):
    """Return every violation in the workspace ``src``, one line each naming where it is."""
    pkgs = packages(src)
    found = []
    used = {pkg: {} for pkg in pkgs}  # pkg -> {import: first file}, for the import graph
    dynamic, named_types, reported = [], [], set()
    for pkg in pkgs:
        for path, is_test, tree in sources(src, pkg):
            where = path.relative_to(src)
            if imports_by_computed_name(tree) and not is_test:
                dynamic.append((pkg, where))
            if not is_test:
                named_types += [(msg_pkg, name, f'{where}:{line}')
                                for msg_pkg, name, line in message_types(tree)]
            allowed = declared(src, pkg, TEST_TAGS if is_test else RUNTIME_TAGS)
            for module, line in imports(tree):
                if module == pkg or module in sys.stdlib_module_names:
                    continue
                used[pkg].setdefault(module, f'{where}:{line}')
                key = KEYS.get(module, module)
                if key not in allowed and (where, module) not in reported:
                    reported.add((where, module))
                    tag = 'test_depend' if is_test else 'exec_depend'
                    found.append(f'{pkg}: {where}:{line} imports {module!r}, which its '
                                 f'package.xml does not declare (<{tag}>{key}</{tag}>)')
    for pkg, where in dynamic:
        allowed = declared(src, pkg, RUNTIME_TAGS)
        for msg_pkg, name, named_at in named_types:
            if msg_pkg not in allowed:
                found.append(f'{pkg}: {where} imports message modules by type name, and '
                             f'{named_at} names {name}, but its package.xml does not declare '
                             f'<exec_depend>{msg_pkg}</exec_depend>')
    depends = {pkg: declared(src, pkg, ALL_TAGS) & set(pkgs) for pkg in pkgs}
    for pkg in pkgs:
        for dep in sorted(depends[pkg] - ALLOWED.get(pkg, set())):
            found.append(f'{pkg}: declares {dep}, outside its layer (allowed: '
                         f'{", ".join(sorted(ALLOWED.get(pkg, ()))) or "none"})')
    cycle = find_cycle(depends)
    if cycle:
        found.append('declared dependency cycle: ' + ' -> '.join(cycle))
    cycle = find_cycle({pkg: set(used[pkg]) & set(pkgs) for pkg in pkgs})
    if cycle:
        steps = [f'{a} ({used[a][b]}) -> {b}' for a, b in zip(cycle, cycle[1:])]
        found.append('import cycle: ' + '; '.join(steps))
    for pkg in pkgs:
        found += metadata_problems(src, pkg)
    found += sim_problems(src, used.get('aff_sim', {}))
    return found


def metadata_problems(src, pkg):
    """Return where setup.py and package.xml of ``pkg`` disagree."""
    root = ET.parse(src / pkg / 'package.xml').getroot()
    setup = setup_keywords(src / pkg / 'setup.py')
    found = []
    for field in ('name', 'version', 'description'):
        xml_value = ' '.join(root.findtext(field, '').split())
        if setup.get(field) != xml_value:
            found.append(f'{pkg}: setup.py {field}={setup.get(field)!r} but package.xml says '
                         f'{xml_value!r}')
    # ament_python: the dependencies are package.xml's, not pip's.
    if setup.get('install_requires') != ['setuptools']:
        found.append(f'{pkg}: setup.py install_requires={setup.get("install_requires")!r}; '
                     "expected ['setuptools'] (dependencies go in package.xml)")
    return found


def sim_problems(src, sim_imports):
    """Return why aff_sim holds more than the simulated world (orchestrator, CLI, bags, plots)."""
    if not (src / 'aff_sim').is_dir():
        return []
    found = [f'aff_sim: {where} imports {module!r} (orchestrator, CLI, bag or plot code)'
             for module, where in sorted(sim_imports.items()) if module in NOT_IN_SIM]
    scripts = setup_keywords(src / 'aff_sim' / 'setup.py').get('entry_points', {})
    for script in scripts.get('console_scripts', []):
        name, target = (s.strip() for s in script.split('='))
        if not (name.endswith('_node') and target == f'aff_sim.{name}:main'):
            found.append(f'aff_sim: console script {script!r} is not one of its nodes')
    return found


def test_every_import_is_declared_and_the_packages_form_the_intended_dag():
    assert packages(SRC) == sorted(ALLOWED)
    found = problems(SRC)
    assert not found, '\n'.join(found)


def test_aff_sim_has_only_the_world_and_its_nodes():
    """No orchestrator, CLI, bag, plot or summary code: the imports and scripts say so."""
    scripts = setup_keywords(SRC / 'aff_sim' / 'setup.py')['entry_points']['console_scripts']
    assert sorted(s.split('=')[0].strip() for s in scripts) == [
        'downlink_node', 'leader_node', 'plant_node', 'uplink_node']
    modules = {m for _, _, tree in sources(SRC, 'aff_sim') for m, _ in imports(tree)}
    assert modules & NOT_IN_SIM == set()
    assert declared(SRC, 'aff_sim', ALL_TAGS) & set(packages(SRC)) == {'aff_common'}


def _append(path, text):
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write(text)


def _replace(path, old, new):
    text = path.read_text(encoding='utf-8')
    assert old in text, (path, old)
    path.write_text(text.replace(old, new), encoding='utf-8')


def _xml_add(path, element):
    _replace(path, '  <export>', f'  {element}\n\n  <export>')


# Each breaks a copy of the workspace one way; the check must name what broke and where.
BREAKAGES = {
    'import in a function': (
        lambda s: _append(s / 'aff_sensors/aff_sensors/navigation.py',
                          '\n\ndef _plot():\n    import pandas\n    return pandas\n'),
        ['aff_sensors: aff_sensors/aff_sensors/navigation.py:', "imports 'pandas'",
         '<exec_depend>pandas</exec_depend>']),
    'dropped declaration': (
        lambda s: _replace(s / 'aff_sim/package.xml',
                           '<exec_depend>python3-yaml</exec_depend>', ''),
        ['aff_sim: aff_sim/aff_sim/helicopter/params.py:', "imports 'yaml'",
         '<exec_depend>python3-yaml</exec_depend>']),
    'test import without test_depend': (
        lambda s: _append(s / 'aff_guidance/test/test_accel_law.py', '\nimport matplotlib\n'),
        ['aff_guidance: aff_guidance/test/test_accel_law.py:', "imports 'matplotlib'",
         '<test_depend>python3-matplotlib</test_depend>']),
    'upward import': (
        lambda s: _append(s / 'aff_sim/aff_sim/leader.py',
                          '\n\ndef _cli():\n    from aff_bringup import cli\n    return cli\n'),
        ['aff_sim: aff_sim/aff_sim/leader.py:', "imports 'aff_bringup'", 'import cycle: ',
         'aff_sim (aff_sim/aff_sim/leader.py:', ') -> aff_bringup; aff_bringup (aff_bringup/',
         'orchestrator, CLI, bag or plot code']),
    'declared cycle': (
        lambda s: _xml_add(s / 'aff_sim/package.xml', '<exec_depend>aff_autopilot</exec_depend>'),
        ['declared dependency cycle: aff_autopilot -> aff_sim -> aff_autopilot',
         'aff_sim: declares aff_autopilot, outside its layer (allowed: aff_common)']),
    'message type recorded by name': (
        lambda s: _append(s / 'aff_bringup/aff_bringup/graph.py',
                          "\nMARKERS = 'visualization_msgs/msg/MarkerArray'\n"),
        ['aff_recording: aff_recording/aff_recording/bag.py imports message modules by type '
         'name, and aff_bringup/aff_bringup/graph.py:', 'visualization_msgs/msg/MarkerArray',
         '<exec_depend>visualization_msgs</exec_depend>']),
    'setup.py disagrees': (
        lambda s: _replace(s / 'aff_guidance/setup.py', "version='0.1.0'", "version='0.2.0'"),
        ["aff_guidance: setup.py version='0.2.0' but package.xml says '0.1.0'"]),
    'a CLI in aff_sim': (
        lambda s: _replace(s / 'aff_sim/setup.py', "'plant_node = aff_sim.plant_node:main',",
                           "'plant_node = aff_sim.plant_node:main', 'sim = aff_sim.cli:main',"),
        ["aff_sim: console script 'sim = aff_sim.cli:main' is not one of its nodes"]),
}


@pytest.mark.parametrize('case', sorted(BREAKAGES))
def test_a_broken_copy_of_the_workspace_fails_naming_package_module_and_file(tmp_path, case):
    src = tmp_path / 'src'
    shutil.copytree(SRC, src, ignore=shutil.ignore_patterns('__pycache__', '*.egg-info'))
    breakage, expected = BREAKAGES[case]
    breakage(src)
    report = '\n'.join(problems(src))
    for words in expected:
        assert words in report, report
