# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The command line of the scripts that measure a table for the docs: print it, or update it.

``table_main(table, name, description)`` runs ``table()`` and prints its markdown; with
``--update FILE`` it also rewrites the part of FILE between ``<!-- name -->`` and
``<!-- /name -->``, and fails if the markers are not there once.
"""

import argparse
import re


def replace_section(doc, name, text):
    """Return ``doc`` with the part between the markers of ``name`` replaced by ``text``."""
    new, n = re.subn(f'(<!-- {name} -->\n).*?(<!-- /{name} -->)',
                     lambda m: m.group(1) + text + '\n' + m.group(2), doc, flags=re.S)
    if n != 1:
        raise ValueError(f'no <!-- {name} --> markers')
    return new


def table_main(table, name, description):
    """Print ``table()``, or write it into a markdown file between the markers of ``name``."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument('--update', help='markdown file to rewrite between the markers')
    args = p.parse_args()
    text = table()
    print(text)
    if not args.update:
        return
    with open(args.update, encoding='utf-8') as f:
        doc = f.read()
    try:
        doc = replace_section(doc, name, text)
    except ValueError as err:
        raise SystemExit(f'{args.update}: {err}') from None
    with open(args.update, 'w', encoding='utf-8') as f:
        f.write(doc)
