# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""cdpc_ros: ROS 2 Jazzy nodes for a planar cable-driven parallel crane."""


def _read_version():
    import os
    import re

    here = os.path.dirname(os.path.abspath(__file__))
    for path in (os.path.join(here, '..', 'package.xml'),):
        if os.path.exists(path):
            with open(path, encoding='utf-8') as f:
                return re.search(r'<version>([^<]+)</version>', f.read()).group(1)
    try:
        from importlib.metadata import version

        return version('cdpc_ros')
    except Exception:  # pragma: no cover
        return 'unknown'


__version__ = _read_version()
