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


def test_no_rclpy_below_model():
    offenders = []
    for f in glob.glob(os.path.join(ROOT, 'cdpc_ros', 'model', '*.py')):
        with open(f, encoding='utf-8') as fh:
            if re.search(r'^\s*(import|from)\s+rclpy', fh.read(), re.M):
                offenders.append(f)
    assert not offenders


#: Python modules -> their rosdep key; None: no rosdep key, pip (named in package.xml's comment).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'can': 'python3-can', 'matplotlib': 'python3-matplotlib',
               'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
               'catkin_pkg': 'python3-catkin-pkg', 'sympy': 'python3-sympy',
               'ruckig': None, 'canopen': None, 'rosbags': None, 'mujoco': None}
#: Imports that are this repository's own modules.
LOCAL = {'cdpc_ros', 'bench', 'helpers', 'conftest', 'dds_shm', 'derive_icr_polynomial',
         'test_ros2_cli', 'test_ros2_cli_bridge'}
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


def test_the_public_api_of_model_drives_and_the_commander_has_type_hints():
    """Every public function and method: each argument and the return annotated."""
    import ast

    files = glob.glob(os.path.join(ROOT, 'cdpc_ros', 'model', '*.py')) + \
        glob.glob(os.path.join(ROOT, 'cdpc_ros', 'drives', '*.py')) + \
        [os.path.join(ROOT, 'cdpc_ros', 'commander.py')]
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


def test_no_import_cycle_between_the_modules_of_cdpc_ros():
    """Module-level relative imports form no cycle (TYPE_CHECKING blocks and imports inside
    functions, which run later, aside; ``from . import x`` depends on module x, not on the
    package)."""
    import ast

    root = os.path.join(ROOT, 'cdpc_ros')
    mods = {}
    for f in glob.glob(os.path.join(root, '**', '*.py'), recursive=True):
        name = '.'.join(['cdpc_ros'] + os.path.relpath(f[:-3], root).split(os.sep))
        mods[name[:-len('.__init__')] if name.endswith('.__init__') else name] = f
    graph = {m: set() for m in mods}
    for m, f in mods.items():
        with open(f, encoding='utf-8') as fh:
            tree = ast.parse(fh.read())
        package = m if f.endswith('__init__.py') else m.rsplit('.', 1)[0]
        for node in tree.body:
            if not (isinstance(node, ast.ImportFrom) and node.level > 0):
                continue
            parts = package.split('.')
            module = [node.module] if node.module else []
            base = '.'.join(parts[:len(parts) - node.level + 1] + module)
            subs = [f'{base}.{a.name}' for a in node.names if f'{base}.{a.name}' in mods]
            graph[m] |= set(subs) if subs else ({base} & set(mods))
    state, cycles = {}, []

    def visit(u, path):
        state[u] = 'open'
        for v in sorted(graph[u]):
            if state.get(v) == 'open':
                cycles.append(path[path.index(v):] + [v])
            elif v not in state:
                visit(v, path + [v])
        state[u] = 'done'

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert sum(len(g) for g in graph.values()) > 50          # the walk saw the imports
    assert not cycles, cycles
