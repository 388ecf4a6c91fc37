# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Configuration of the drive chain: each drive's units, and the master's own settings."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math

import numpy as np

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.errors import DriveConfigError


@dataclass(frozen=True)
class DriveConfig:
    """Units of one drive: winch angle (rad) <-> drive counts.

    ``counts = sign * q * gear_ratio * counts_per_revolution / (2 pi) + offset``, with q the winch
    angle and offset in counts; torque actual is per mille of ``rated_torque`` (N m at the motor).
    """

    node_id: int
    counts_per_revolution: int
    gear_ratio: float
    sign: int
    offset: int
    rated_torque: float

    def __post_init__(self):
        if not 1 <= int(self.node_id) <= 127:
            raise DriveConfigError(f'drive node id {self.node_id} is not in 1..127')
        if not self.counts_per_revolution > 0:
            raise DriveConfigError(f'drive {self.node_id}: counts_per_revolution must be > 0, '
                                   f'got {self.counts_per_revolution}')
        if not (math.isfinite(self.gear_ratio) and self.gear_ratio > 0):
            raise DriveConfigError(f'drive {self.node_id}: gear_ratio must be > 0, '
                                   f'got {self.gear_ratio}')
        if self.sign not in (1, -1):
            raise DriveConfigError(f'drive {self.node_id}: sign must be 1 or -1, got {self.sign}')
        if not (math.isfinite(self.rated_torque) and self.rated_torque > 0):
            raise DriveConfigError(f'drive {self.node_id}: rated_torque must be > 0')

    @property
    def counts_per_rad(self) -> float:
        """Drive counts per winch radian (signed)."""
        return self.sign * self.gear_ratio * self.counts_per_revolution / (2 * math.pi)

    def to_counts(self, q: float) -> int:
        """Winch angle (rad) to drive position (counts)."""
        return int(round(q * self.counts_per_rad + self.offset))

    def to_rad(self, counts: float) -> float:
        """Drive position (counts) to winch angle (rad)."""
        return (counts - self.offset) / self.counts_per_rad

    def effort(self, torque_per_mille: float) -> float:
        """Torque actual (per mille of rated) to winch torque (N m)."""
        return self.sign * torque_per_mille * 1e-3 * self.rated_torque * self.gear_ratio


@dataclass(frozen=True)
class MasterConfig:
    """The CANopen master's settings (the motor bridge's parameters of the same names).

    Attributes
    ----------
    interface, channel, bitrate
        The python-can bus (``can.*``).
    rate : float
        SYNC rate (Hz), ``control_rate``.
    heartbeat_period : float
        The drives' heartbeat producer time written to 0x1017 (s).
    heartbeat_timeout : float
        The master's consumer time of the drives' heartbeats (s).
    tpdo_timeout_cycles : int
        SYNCs in a row a drive may leave unanswered by its position TPDO while the other drives
        answer them (while enabled).
    boot_timeout, sdo_timeout : float
        (s)
    node_id : int
        The master's node id, whose heartbeat the drives consume (``master.node_id``).
    master_heartbeat_period : float
        The master's heartbeat producer time (s).
    consumer_time : float
        Written to every drive's 0x1016:01 (s): silent this long, the master is lost.
    abort_option : int
        0x6007 of every drive: 0 no action, 1 fault, 2 disable voltage, 3 quick stop.
    allow_unsupervised : bool
        Accept drives without 0x1016 or 0x6007 (a warning at every configure).
    eds : tuple of str
        EDS file of the drives: none (the built-in dictionary), one for all, or one per drive.
    """

    interface: str = 'socketcan'
    channel: str = 'can0'
    bitrate: int = 1_000_000
    rate: float = 200.0
    heartbeat_period: float = 0.05
    heartbeat_timeout: float = 0.15
    tpdo_timeout_cycles: int = 3
    boot_timeout: float = 2.0
    sdo_timeout: float = 0.3
    node_id: int = 127
    master_heartbeat_period: float = 0.05
    consumer_time: float = 0.15
    abort_option: int = 3
    allow_unsupervised: bool = False
    eds: tuple = field(default_factory=tuple)

    def __post_init__(self):
        for name in ('rate', 'heartbeat_period', 'heartbeat_timeout', 'boot_timeout',
                     'sdo_timeout', 'master_heartbeat_period', 'consumer_time'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise DriveConfigError(f'{name} must be a finite number > 0, got {value!r}')
        for name, param in (('heartbeat_period', 'heartbeat_period'),
                            ('master_heartbeat_period', 'master.heartbeat_period'),
                            ('consumer_time', 'master.consumer_time')):
            ms = getattr(self, name) * 1e3          # 0x1017 and 0x1016:01 hold milliseconds
            if abs(ms - round(ms)) > 1e-6 or round(ms) < 1:
                raise DriveConfigError(f'{param} {getattr(self, name)!r} s is not a whole '
                                       'number of milliseconds (at least 1): 0x1017 and 0x1016 '
                                       'hold milliseconds')
        if not 1 <= int(self.tpdo_timeout_cycles) <= 1000:
            raise DriveConfigError(f'tpdo_timeout_cycles {self.tpdo_timeout_cycles} is not in '
                                   '1..1000')
        if not 1 <= int(self.node_id) <= 127:
            raise DriveConfigError(f'master.node_id {self.node_id} is not in 1..127')
        if self.abort_option not in c.ABORT_ACTIONS:
            raise DriveConfigError(f'master.abort_option {self.abort_option} is not one of '
                                   f'{sorted(c.ABORT_ACTIONS)} ({c.ABORT_ACTIONS})')
        if not self.consumer_time * 1e3 < 0xFFFF:
            raise DriveConfigError(f'master.consumer_time {self.consumer_time} s does not fit '
                                   '0x1016 (at most 65.534 s)')
        if self.consumer_time <= self.master_heartbeat_period:
            raise DriveConfigError(
                f'master.consumer_time {self.consumer_time} s must exceed '
                f'master.heartbeat_period {self.master_heartbeat_period} s (3 periods is usual)')
        if self.master_heartbeat_period < 1.0 / self.rate - 1e-12:
            raise DriveConfigError(
                f'master.heartbeat_period {self.master_heartbeat_period} s is shorter than one '
                f'control period ({1.0 / self.rate:g} s): the heartbeat goes out from the cycle '
                'thread')
        if self.heartbeat_timeout <= self.heartbeat_period:
            raise DriveConfigError(f'heartbeat_timeout {self.heartbeat_timeout} s must exceed '
                                   f'heartbeat_period {self.heartbeat_period} s')

    def eds_for(self, index: int, count: int) -> str | None:
        """Return the EDS path of the index-th of count drives, or None."""
        if not self.eds:
            return None
        if len(self.eds) == 1:
            return self.eds[0]
        if len(self.eds) != count:
            raise DriveConfigError(f'drives.eds names {len(self.eds)} files for {count} drives: '
                                   'give one for all or one per drive')
        return self.eds[index]

    @property
    def consumer_entry(self) -> int:
        """0x1016:01 of every drive: the master's node id << 16 | consumer time in ms."""
        return (int(self.node_id) << 16) | int(round(self.consumer_time * 1e3))


def winch_angles(configs: Sequence[DriveConfig], counts: Mapping[int, float]) -> np.ndarray:
    """Drive positions by node id (counts) to winch angles (rad), in the order of ``configs``."""
    return np.array([cfg.to_rad(counts[cfg.node_id]) for cfg in configs])


def drive_counts(configs: Sequence[DriveConfig], q: Sequence[float]) -> dict[int, int]:
    """Winch angles (rad, in the order of ``configs``) to drive positions by node id (counts)."""
    return {cfg.node_id: cfg.to_counts(qi) for cfg, qi in zip(configs, q)}


def read_drives_yaml(path: str) -> list[DriveConfig]:
    """Read the DriveConfig of winch 1, 2, 3 from a drives parameter file (its ``/**`` section).

    The bridge's ``drives.*`` parameters as config/drives.yaml sets them, for the tools that
    decode the bus without a bridge (the simulated drives, the bus analysis of a run).
    """
    import yaml

    with open(path, encoding='utf-8') as f:
        p = (yaml.safe_load(f) or {})['/**']['ros__parameters']['drives']
    return [DriveConfig(int(p['node_ids'][i]), int(p['counts_per_revolution'][i]),
                        float(p['gear_ratio'][i]), int(p['sign'][i]), int(p['offset'][i]),
                        float(p['rated_torque'][i])) for i in range(3)]
