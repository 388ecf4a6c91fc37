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
