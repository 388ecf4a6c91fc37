# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The generated parts of the docs (parameter tables, the README's layout) match the code."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, 'scripts', 'generated_docs.py')


def _generated_docs(*args, parameters_md=None, readme=None):
    """Run scripts/generated_docs.py in its own process, optionally on other files."""
    code = ['import sys', f'sys.path.insert(0, {os.path.dirname(SCRIPT)!r})',
            'import generated_docs as g']
    if parameters_md:
        code.append(f'g.PARAMETERS_MD = {str(parameters_md)!r}')
    if readme:
        code.append(f'g.README = {str(readme)!r}')
    code.append(f'sys.exit(g.main({list(args)!r}))')
    return subprocess.run([sys.executable, '-c', '\n'.join(code)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def test_the_generated_docs_are_in_step_with_the_code():
    done = _generated_docs('--check')
    assert done.returncode == 0, done.stderr[-2000:]


def test_the_check_finds_a_stale_table_and_a_stale_layout_and_writes_nothing(tmp_path):
    with open(os.path.join(ROOT, 'docs', 'parameters.md'), encoding='utf-8') as f:
        tables = f.read()
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    stale_md = tmp_path / 'parameters.md'
    stale_md.write_text(tables.replace('| `control_rate` | `200.0` |',
                                       '| `control_rate` | `100.0` |'))
    stale_readme = tmp_path / 'README.md'
    stale_readme.write_text(readme.replace('cdpc_ros/model/', 'cdpc_ros/modl/'))
    before = (stale_md.read_text(), stale_readme.read_text())
    done = _generated_docs('--check', parameters_md=stale_md, readme=stale_readme)
    assert done.returncode == 1
    assert str(stale_md) in done.stderr or 'parameters.md' in done.stderr
    assert 'README.md' in done.stderr
    assert (stale_md.read_text(), stale_readme.read_text()) == before
    # without --check it rewrites both to what the code declares
    assert _generated_docs(parameters_md=stale_md, readme=stale_readme).returncode == 0
    assert (stale_md.read_text(), stale_readme.read_text()) == (tables, readme)


def test_a_measured_table_replaces_only_its_own_section():
    sys.path.insert(0, os.path.dirname(SCRIPT))
    try:
        from doc_tables import replace_section
    finally:
        sys.path.remove(os.path.dirname(SCRIPT))
    doc = 'a\n<!-- t -->\nold\n<!-- /t -->\nb <!-- u -->\nkeep\n<!-- /u -->\n'
    assert replace_section(doc, 't', 'new') == doc.replace('old', 'new')
    import pytest

    with pytest.raises(ValueError, match='no <!-- v --> markers'):
        replace_section(doc, 'v', 'x')
    # every table script's markers are in its doc
    for script, doc_file, name in (('sensitivity_table.py', 'model.md', 'sensitivity-table'),
                                   ('model_table.py', 'model.md', 'model-table'),
                                   ('calibration_table.py', 'calibration.md',
                                    'calibration-table')):
        with open(os.path.join(ROOT, 'scripts', script), encoding='utf-8') as f:
            assert f"'{name}'" in f.read(), script
        with open(os.path.join(ROOT, 'docs', doc_file), encoding='utf-8') as f:
            text = f.read()
        assert f'<!-- {name} -->' in text and f'<!-- /{name} -->' in text, (doc_file, name)
