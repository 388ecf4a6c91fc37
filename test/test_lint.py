# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""ROS-style linters: flake8, pep257 (pydocstyle), copyright headers, package.xml, one version."""

import glob
import os
import re
import subprocess
import sys
import warnings

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCES = ['cdpc_ros', 'test', 'bench', 'scripts', 'launch', 'setup.py']


def _python_files():
    files = []
    for s in SOURCES:
        path = os.path.join(ROOT, s)
        if os.path.isfile(path):
            files.append(path)
        else:
            files += glob.glob(os.path.join(path, '**', '*.py'), recursive=True)
    return sorted(files)


def test_flake8():
    files = _python_files()
    cfg = os.path.join(ROOT, 'setup.cfg')
    res = subprocess.run([sys.executable, '-m', 'flake8', '--config', cfg, *files],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr


def test_pep257():
    files = [f for f in _python_files() if '/test/' not in f]
    res = subprocess.run([sys.executable, '-m', 'pydocstyle', '--config',
                          os.path.join(ROOT, 'setup.cfg'), *files],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr


def test_copyright_headers():
    missing = []
    files = _python_files() + glob.glob(os.path.join(ROOT, 'scripts', '*.sh'))
    for f in files:
        with open(f, encoding='utf-8') as fh:
            head = fh.read(600)
        if not re.search(r'Copyright 20\d\d cdpc_ros maintainers', head) \
                or 'Apache License, Version 2.0' not in head:
            missing.append(os.path.relpath(f, ROOT))
    assert not missing, f'files without the copyright header: {missing}'


@pytest.mark.parametrize('pkg', ['package.xml', 'cdpc_interfaces/package.xml'])
def test_package_xml_parses_without_warnings(pkg):
    from catkin_pkg.package import parse_package

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        warns = []
        package = parse_package(os.path.join(ROOT, pkg), warnings=warns)
    assert not warns, warns
    assert not [w for w in caught if 'catkin' in str(w.filename)], caught
    package.validate()


def test_one_version_everywhere():
    from catkin_pkg.package import parse_package

    versions = {parse_package(os.path.join(ROOT, p)).version
                for p in ('package.xml', 'cdpc_interfaces/package.xml')}
    assert len(versions) == 1
    out = subprocess.run([sys.executable, 'setup.py', '--version'], capture_output=True, text=True,
                         cwd=ROOT).stdout.strip().splitlines()[-1]
    assert out in versions
    import cdpc_ros

    assert cdpc_ros.__version__ in versions


#: Python modules -> their rosdep key; None: no rosdep key, pip (named in package.xml's comment).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'can': 'python3-can', 'matplotlib': 'python3-matplotlib',
               'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
               'catkin_pkg': 'python3-catkin-pkg', 'sympy': 'python3-sympy',
               'ruckig': None, 'canopen': None, 'rosbags': None, 'mujoco': None,
               'foxglove': None, 'google': None, 'websockets': None}
#: Imports that are this repository's own modules.
LOCAL = {'cdpc_ros', 'bench', 'helpers', 'conftest', 'dds_shm', 'derive_icr_polynomial',
         'test_ros2_cli', 'test_ros2_cli_bridge', 'test_can_process', 'doc_tables'}
#: Test dependencies run as tools (python -m), not imported.
TOOLS = {'python3-flake8', 'python3-pydocstyle'}


def _imported(*folders):
    """Top-level names of the absolute imports under folders, without the standard library."""
    import ast

    names = set()
    for folder in folders:
        for f in glob.glob(os.path.join(ROOT, folder, '**', '*.py'), recursive=True):
            with open(f, encoding='utf-8') as fh:
                tree = ast.parse(fh.read(), f)
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names |= {a.name.split('.')[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in LOCAL}


def _keys(modules):
    return {ROSDEP_KEYS.get(m, m) for m in modules} - {None}


def test_package_xml_declares_what_the_code_imports():
    """exec_depend: what cdpc_ros and launch/ import; test_depend: what the tests add."""
    from catkin_pkg.package import parse_package

    package = parse_package(os.path.join(ROOT, 'package.xml'))
    execs = {d.name for d in package.exec_depends}
    tests = {d.name for d in package.test_depends}
    runtime = _imported('cdpc_ros', 'launch')
    assert _keys(runtime) - execs == set(), 'exec_depend missing'
    assert execs - _keys(runtime) == set(), 'exec_depend nothing imports'
    checks = _imported('test', 'bench', 'scripts') - runtime
    assert _keys(checks) - execs - tests == set(), 'test_depend missing'
    assert tests - _keys(checks) - TOOLS == set(), 'test_depend nothing imports'
    with open(os.path.join(ROOT, 'package.xml'), encoding='utf-8') as fh:
        comment = ' '.join(re.findall(r'<!--(.*?)-->', fh.read(), re.S))
    pip_only = sorted(m for m in runtime if ROSDEP_KEYS.get(m, '') is None)
    assert pip_only and all(m in comment for m in pip_only), (pip_only, comment)
    with open(os.path.join(ROOT, 'requirements.in'), encoding='utf-8') as fh:
        wanted = fh.read()
    assert all(re.search(rf'^{m}\b', wanted, re.M) for m in pip_only)


def test_the_public_api_of_the_model_the_master_the_bridge_core_and_the_commander_has_hints():
    """Every public function and method: each argument and the return annotated."""
    import ast

    files = [f for folder in ('model', 'canopen_master', 'bridge_core')
             for f in glob.glob(os.path.join(ROOT, 'cdpc_ros', folder, '*.py'))] + \
        [os.path.join(ROOT, 'cdpc_ros', 'client', 'commander.py')]
    bare = []

    def visit(body, where, cls=None):
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith('_'):
                visit(node.body, where, node.name)
            elif isinstance(node, ast.FunctionDef) and (
                    not node.name.startswith('_') or (cls and node.name == '__init__')):
                a = node.args
                args = [x for x in a.posonlyargs + a.args + a.kwonlyargs
                        if x.arg not in ('self', 'cls')] + [x for x in (a.vararg, a.kwarg) if x]
                if any(x.annotation is None for x in args) or \
                        (node.returns is None and node.name != '__init__'):
                    bare.append(f'{where}:{node.lineno} {cls + "." if cls else ""}{node.name}')

    for f in sorted(files):
        with open(f, encoding='utf-8') as fh:
            visit(ast.parse(fh.read()).body, os.path.relpath(f, ROOT))
    assert not bare, bare


#: Folders of cdpc_ros whose code runs without ROS: no rclpy, no message package.
PURE = ('model', 'planning', 'bridge_core', 'canopen_master', 'timing')
#: Imports a pure folder must not make (top-level names).
ROS_ONLY = re.compile(r'^(rclpy|launch|launch_ros|ament_index_python|cdpc_interfaces|\w+_msgs|'
                      r'\w+_srvs|builtin_interfaces|rcl_interfaces)$')


def import_graph(root=os.path.join(ROOT, 'cdpc_ros')):
    """{module: {(imported module or name, line)}} of every import statement of cdpc_ros.

    Every import counts: at module level, inside functions, and under ``TYPE_CHECKING``.
    ``from a.b import c`` depends on the module a.b.c where there is one, else on a.b; a
    relative import is resolved against the importing module's package.
    """
    import ast

    mods = {}
    for f in glob.glob(os.path.join(root, '**', '*.py'), recursive=True):
        name = '.'.join(['cdpc_ros'] + os.path.relpath(f[:-3], root).split(os.sep))
        mods[name[:-len('.__init__')] if name.endswith('.__init__') else name] = f
    graph = {}
    for m, f in mods.items():
        with open(f, encoding='utf-8') as fh:
            tree = ast.parse(fh.read())
        package = m if f.endswith('__init__.py') else m.rsplit('.', 1)[0]
        edges = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                edges |= {(a.name, node.lineno) for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split('.')
                    base = '.'.join(parts[:len(parts) - node.level + 1]
                                    + ([node.module] if node.module else []))
                else:
                    base = node.module
                for a in node.names:
                    full = f'{base}.{a.name}'
                    edges.add((full if full in mods else base, node.lineno))
        graph[m] = edges
    return graph, mods


def cycles_of(graph):
    """Every cycle of the cdpc_ros modules in an import graph (as lists of modules)."""
    inner = {m: sorted({v for v, _ in e if v in graph and v != m}) for m, e in graph.items()}
    state, cycles = {}, []

    def visit(u, path):
        state[u] = 'open'
        for v in inner[u]:
            if state.get(v) == 'open':
                cycles.append(path[path.index(v):] + [v])
            elif v not in state:
                visit(v, path + [v])
        state[u] = 'done'

    for m in sorted(inner):
        if m not in state:
            visit(m, [m])
    return cycles


def layout_violations(graph):
    """What breaks the layout: sim/ imported by production code, ROS in a pure folder."""
    bad = []
    for m, edges in sorted(graph.items()):
        folder = m.split('.')[1] if m.count('.') else ''
        for target, line in sorted(edges):
            if folder != 'sim' and target.split('.')[:2] == ['cdpc_ros', 'sim']:
                bad.append(f'{m}:{line} imports {target}: production code never imports sim/')
            if folder in PURE and ROS_ONLY.match(target.split('.')[0]):
                bad.append(f'{m}:{line} imports {target}: {folder}/ runs without ROS')
    return bad


def test_the_import_graph_has_no_cycle_and_keeps_the_layout():
    """No cycle among the modules (every import counts), sim/ imported by nothing outside it,
    and no ROS in the pure folders."""
    graph, _ = import_graph()
    assert sum(len(e) for e in graph.values()) > 300          # the walk saw the imports
    assert not cycles_of(graph), cycles_of(graph)
    assert not layout_violations(graph), layout_violations(graph)


@pytest.mark.parametrize('plant', ['cycle', 'sim', 'rclpy'])
def test_the_layout_checks_catch_a_planted_violation(tmp_path, plant):
    """Each rule of the layout check fails on a copy of cdpc_ros with one violation planted."""
    import shutil

    copy = tmp_path / 'cdpc_ros'
    shutil.copytree(os.path.join(ROOT, 'cdpc_ros'), copy,
                    ignore=shutil.ignore_patterns('__pycache__'))
    planted = {'cycle': ('model/params.py', 'from cdpc_ros.model import kinematics\n'),
               'sim': ('kinematics/outputs.py', 'from cdpc_ros.sim import plant\n'),
               'rclpy': ('planning/motion.py', 'if False:\n    import rclpy\n')}[plant]
    with open(copy / planted[0], 'a', encoding='utf-8') as fh:
        fh.write(planted[1])
    graph, _ = import_graph(str(copy))
    if plant == 'cycle':
        assert cycles_of(graph) and not layout_violations(graph)
    else:
        assert layout_violations(graph) and not cycles_of(graph)


#: Largest module (lines) and class (lines) of cdpc_ros: past them logic is in the wrong place.
MAX_MODULE_LINES, MAX_CLASS_LINES = 400, 300


def test_no_module_or_class_is_past_its_size():
    import ast

    _, mods = import_graph()
    big = []
    for m, f in sorted(mods.items()):
        with open(f, encoding='utf-8') as fh:
            text = fh.read()
        if text.count('\n') > MAX_MODULE_LINES:
            big.append(f'{m}: {text.count(chr(10))} lines')
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef) and \
                    node.end_lineno - node.lineno + 1 > MAX_CLASS_LINES:
                big.append(f'{m}.{node.name}: {node.end_lineno - node.lineno + 1} lines')
    assert not big, big
