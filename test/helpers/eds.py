# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""EDS files of drives that lack objects: the shipped EDS with sections taken out."""

import configparser
import os

from cdpc_ros.canopen_master.od import SIM_EDS
from cdpc_ros.paths import config_path

#: What CiA 301 / 402 do not require of a CSP drive and the shipped EDS has.
OPTIONAL_OBJECTS = (0x1006, 0x60C2, 0x60B1, 0x6065, 0x6080, 0x6083, 0x6085, 0x605A, 0x6502,
                    0x1029)


def without(tmp_path, indices, name='drive.eds'):
    """Write the shipped EDS without the objects ``indices``; return its path."""
    eds = configparser.RawConfigParser()
    eds.optionxform = str
    with open(config_path(SIM_EDS), encoding='utf-8') as f:
        eds.read_file(f)
    drop = {f'{i:04X}' for i in indices}
    for section in list(eds.sections()):
        if section[:4].upper() in drop and (len(section) == 4 or section[4:7] == 'sub'):
            eds.remove_section(section)
    for listing in ('MandatoryObjects', 'OptionalObjects', 'ManufacturerObjects'):
        if not eds.has_section(listing):
            continue
        keep = [v for k, v in eds.items(listing) if k != 'SupportedObjects'
                and f'{int(v, 0):04X}' not in drop]
        eds.remove_section(listing)
        eds.add_section(listing)
        eds.set(listing, 'SupportedObjects', str(len(keep)))
        for k, v in enumerate(keep, 1):
            eds.set(listing, str(k), v)
    path = os.path.join(str(tmp_path), name)
    with open(path, 'w', encoding='utf-8') as f:
        eds.write(f)
    return path
