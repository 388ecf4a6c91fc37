# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the motor bridge judges at every SYNC before it moves anything.

Its own stalls, the drives' faults: pure logic over the drive group
(cdpc_ros.canopen_master.master.WinchDrives); the drive core (cdpc_ros.bridge_core.core)
quick-stops on what this finds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import math

from cdpc_ros.canopen_master.config import DriveConfig
from cdpc_ros.canopen_master.drive_state import DriveState
from cdpc_ros.canopen_master.master import WinchDrives


#: A drive's position may move from its last one by what winches.max_velocity covers in
#: REACH_FACTOR times the time between their SYNCs plus REACH_SLACK SYNC periods (the drives'
#: own tracking may overshoot the limit a little; a SYNC sent late stretches one period), or
#: tpdo_timeout_cycles periods if more: a drive allowed to answer that many SYNCs late may
#: have sampled its position that much after the SYNC it answers.
REACH_FACTOR = 1.5
REACH_SLACK = 2.0


class Supervision:
    """The rules the bridge's SYNC cycle checks (see the module docstring).

    Parameters
    ----------
    drives : WinchDrives
    log : callable(level, text, every)
    max_velocity, cycle : float
        ``winches.max_velocity`` (rad/s) and the SYNC period (s): what a drive can reach.
    late_cycles : int
        SYNCs a drive may answer late (``tpdo_timeout_cycles``): the reach's slack in periods
        when more than REACH_SLACK.
    """

    def __init__(self, drives: WinchDrives, log: Callable[[str, str, float], None],
                 max_velocity: float = math.inf, cycle: float = 0.0, late_cycles: int = 0):
        self.drives, self._log = drives, log
        self.max_velocity, self.cycle = max_velocity, cycle
        self.slack = max(REACH_SLACK, float(late_cycles))   # SYNC periods
        self.stalls = 0     # SYNC cycles held up by more than half the consumer time
        self._told = 0.0    # the SYNC whose winch states were told last (s, wall clock)

    def reach(self, cfg: DriveConfig) -> Callable[[float], float]:
        """Return f(dt): the farthest (counts) drive ``cfg`` moves in dt s (see REACH_FACTOR).

        Given to the master (WinchDrives.reach), which keeps no position TPDO beyond it.
        """
        per_rad = abs(cfg.counts_per_rad)
        return lambda dt: per_rad * self.max_velocity * (REACH_FACTOR * dt
                                                         + self.slack * self.cycle)

    def answered(self, snap: Mapping[int, DriveState]) -> float:
        """Return the SYNC (s, wall clock) whose winch states to tell now, or 0.

        The last SYNC every drive answered with its position TPDO, each drive having answered the
        SYNC before it too (the frame labels of cdpc_ros.canopen_master.sync_history), not told
        yet. A drive whose answer is missing, or late past the next SYNC, makes a mixed state:
        its position would belong to another cycle than its neighbours'; none is told until
        every drive answers two SYNCs in a row again.
        """
        labels = {st.tpdo_sync for st in snap.values()}
        if len(labels) != 1 or not all(st.tpdo_follows for st in snap.values()):
            return 0.0
        answered = labels.pop()
        if answered > self._told:
            self._told = answered
            return answered
        return 0.0

    def stall(self, late: float) -> str:
        """Why a cycle ``late`` s after the last one must quick-stop ('' if it need not).

        A stall that, with a heartbeat period before it, may have outlasted the drives'
        consumer time of the master: the drives may have stopped by themselves. A shorter one
        that is more than half of it is counted and warned: the drives still heard the master.
        """
        master = self.drives.master
        if late + master.master_heartbeat_period >= master.consumer_time:
            return (f'the bridge stalled for {late * 1e3:.0f} ms: with a heartbeat period before '
                    f'it, master.consumer_time ({master.consumer_time * 1e3:.0f} ms) may have run '
                    'out and the drives stopped by themselves')
        if late > 0.5 * master.consumer_time:
            self.stalls += 1
            self._log('warning', f'the SYNC cycle stalled for {late * 1e3:.0f} ms (the drives '
                      'hold their targets; the commands are caught up at the winch limits)', 5.0)
        return ''

    def review(self, snap: Mapping[int, DriveState], late: float, mode: str,
               since: float) -> tuple[float, str, bool]:
        """Return (the SYNC to tell or 0, why the drives must quick-stop or '', a fault?).

        :meth:`answered`, then :meth:`judge`.
        """
        return (self.answered(snap), *self.judge(late, mode, since))

    def judge(self, late: float, mode: str, since: float) -> tuple[str, bool]:
        """Return (why the drives must quick-stop or '', whether it is a fault) for a SYNC.

        ``late``: since the last cycle (s); ``mode``: the bridge's; ``since``: EMCY frames
        before it were handled. A drive fault is reported even in a quick stop (latched).
        """
        stall = self.stall(late) if mode != 'quick_stop' else ''
        faults = self.faults(since, mode in ('run', 'halted'))
        if faults and mode != 'quick_stop':
            return faults, True
        return stall, False

    def faults(self, since: float, enabled: bool) -> str:
        """Return the drives' new faults, in words ('' if none).

        Heartbeat, EMCY, FAULT, a drive that left OPERATION ENABLED (``enabled``), a bus error;
        EMCY frames before ``since`` aside.
        """
        new = self.drives.check(since, enabled=enabled)
        return '; '.join(f'drive {n}: {why}' for n, why in sorted(new.items()))


def winch_states(configs: Sequence[DriveConfig], snap: Mapping[int, DriveState],
                 has_velocity: Mapping[int, bool], has_torque: Mapping[int, bool]) -> tuple:
    """Return (angles rad, velocities rad/s or NaN, efforts N m or None) of a drive snapshot."""
    q, qd, eff = [], [], []
    for cfg in configs:
        st = snap[cfg.node_id]
        q.append(cfg.to_rad(st.position))
        qd.append(st.velocity / cfg.counts_per_rad if has_velocity[cfg.node_id] else math.nan)
        eff.append(cfg.effort(st.torque))
    return q, qd, eff if all(has_torque.values()) else None


__all__ = ['Supervision', 'winch_states']
