# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Shared fixtures of the cdpc_ros tests."""

import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


@pytest.fixture(scope='session')
def crane():
    from cdpc_ros.paths import default_crane

    return default_crane()


@pytest.fixture(scope='session')
def paper_crane():
    from cdpc_ros.model import load_yaml

    return load_yaml(os.path.join(ROOT, 'config', 'paper_fig4.yaml'))


def pytest_sessionstart(session):
    """Start without the shared memory of Fast DDS participants that an earlier run killed."""
    from dds_shm import clean

    clean()
