# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Write requirements.txt from the current venv (run after pip install -r requirements.in).

The ROS wheels embed egg-info distributions (rclpy, std_msgs, ...) that are not on PyPI under those
names; only the distributions pip really installed (with a .dist-info) are pinned.
"""

import importlib.metadata as md
import subprocess
import sys

HEADER = (
    '# Pinned environment of cdpc_ros on machines without ROS (make setup installs it).\n'
    '# Direct requirements are in requirements.in; regenerate with\n'
    '# .venv/bin/pip install -r requirements.in && .venv/bin/python scripts/lock_requirements.py\n'
)


def main():
    """Write requirements.txt."""
    frozen = subprocess.run([sys.executable, '-m', 'pip', 'freeze', '--exclude-editable'],
                            check=True, capture_output=True, text=True).stdout.split()
    keep = []
    for line in frozen:
        if '==' not in line:
            continue
        dist = md.distribution(line.split('==')[0])
        if str(getattr(dist, '_path', '')).endswith('.egg-info'):
            continue
        keep.append(line)
    with open('requirements.txt', 'w', encoding='utf-8') as f:
        f.write(HEADER + '\n'.join(sorted(keep, key=str.lower)) + '\n')
    print(f'pinned {len(keep)} distributions')


if __name__ == '__main__':
    main()
