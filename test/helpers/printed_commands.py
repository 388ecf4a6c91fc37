# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Every ``ros2`` command printed in README.md, docs/ and the YAML comments, as printed.

A command is a line of a fenced code block, an inline code span of four words or more (shorter
spans such as ``ros2 bag record`` name a tool), or a YAML comment line, that starts with ``ros2 ``.
"""

import glob
import os
import re

from .ros2cli import ROOT


def _markdown(text):
    found = []
    for block in re.findall(r'```[a-z]*\n(.*?)```', text, re.S):
        for line in block.splitlines():
            line = line.split('  #')[0].strip()
            if line.startswith('ros2 '):
                found.append(line)
    prose = re.sub(r'```.*?```', '', text, flags=re.S)
    for span in re.findall(r'`(ros2 [^`]+)`', prose):
        span = ' '.join(span.split())
        if len(span.split()) >= 4:
            found.append(span)
    return found


def _yaml(text):
    return [line.lstrip('#').strip() for line in text.splitlines()
            if line.startswith('#') and line.lstrip('#').strip().startswith('ros2 ')]


def printed_commands():
    """{command: [files that print it]} over README.md, docs/*.md and config/*.yaml."""
    commands = {}
    files = [os.path.join(ROOT, 'README.md')]
    files += sorted(glob.glob(os.path.join(ROOT, 'docs', '*.md')))
    yamls = sorted(glob.glob(os.path.join(ROOT, 'config', '*.yaml')))
    for path in files + yamls:
        with open(path) as f:
            text = f.read()
        for command in (_yaml(text) if path.endswith('.yaml') else _markdown(text)):
            commands.setdefault(command, []).append(os.path.relpath(path, ROOT))
    return commands
