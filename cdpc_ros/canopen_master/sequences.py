# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The sequences of the drive group: wait for the drives, enable, quick stop, disable, goodbye.

Each runs cycles synchronously (RPDOs, SYNC, the master's heartbeat when due) under the group's
bus lock, and each step has a bounded time; a drive that does not get there is named. They are
methods of :class:`cdpc_ros.canopen_master.master.WinchDrives`, which calls them on itself.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import threading
import time
from typing import Protocol

import can
import canopen

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.bus_watch import OPERATIONAL
from cdpc_ros.canopen_master.errors import DriveError, DriveNotResponding


class DriveGroup(Protocol):
    """What the sequences use of a drive group (cdpc_ros.canopen_master.master.WinchDrives)."""

    rate: float
    heartbeat_timeout: float
    master: object                       # MasterConfig: boot_timeout, interface, channel
    network: object                      # canopen.Network, None when closed
    nodes: dict                          # node id -> canopen.RemoteNode
    booted: dict[int, threading.Event]   # node id -> set by the drive's boot-up message
    has_velocity: dict[int, bool]
    watch: object                        # BusWatch: NMT states, the drives held by SDO
    reach: dict                          # node id -> f(dt): the farthest it moves (counts)
    bus_lock: object

    def heartbeat(self) -> bool: ...
    def configure(self, nids: list[int] | None = None) -> None: ...

    def snapshot(self) -> dict: ...

    def positions(self) -> dict[int, int]: ...

    def alive(self) -> list[int]: ...

    def start(self) -> None: ...

    def send_cycle(self, controlwords: Mapping[int, int],
                   targets: Mapping[int, float]) -> None: ...

    def report_bus_error(self, error: str) -> None: ...

    def end_heartbeat(self) -> None: ...


#: How long a disable may take (s).
DISABLE_TIMEOUT = 0.3


def run_cycles(group: DriveGroup, controlword: int, until: Callable[[dict], bool] | None = None,
               timeout: float = 1.0, targets: Mapping[int, float] | None = None) -> bool:
    """Send cycles of one controlword until ``until(snapshot)`` or the timeout.

    The targets are ``targets`` (counts per node id) or each drive's present position. Returns
    whether ``until`` held (True without one, after the timeout).
    """
    period = 1.0 / group.rate
    deadline = time.monotonic() + timeout
    while True:
        group.heartbeat()
        snap = group.snapshot()
        if until is not None and until(snap):
            return True
        if time.monotonic() > deadline:
            return until is None
        tg = targets or {nid: st.position for nid, st in snap.items()}
        with group.bus_lock:
            group.send_cycle({nid: controlword for nid in tg}, tg)
        time.sleep(period)


def _all_in(*states):
    return lambda snap: all(st.cia402_state in states for st in snap.values())


def enable(group: DriveGroup) -> dict[int, int]:
    """NMT start, fault reset, then shutdown, switch on, enable operation at the present position.

    Returns the held positions (counts per node id).

    Raises
    ------
    DriveError
        Naming the drives that did not reach a state, and the state they are in.
    """
    from cdpc_ros.canopen_master.configure import DriveSdo
    watch = group.watch
    with watch.hold_lock:           # a hold under way ends first; one decided before is void
        watch.enables += 1
        watch.held.clear()
    reconfigure_reset(group)
    for nid, node in group.nodes.items():     # no old RPDO target is acted on at the start
        sdo = DriveSdo(node, nid)
        sdo.write(c.TARGET_POSITION, sdo.read(c.POSITION_ACTUAL))
    group.start()
    run_cycles(group, c.CW_DISABLE_VOLTAGE, timeout=0.05)   # the first TPDOs
    hold = group.positions()
    reset = _all_in(c.SWITCH_ON_DISABLED, c.READY, c.SWITCHED_ON, c.OPERATION_ENABLED)
    run_cycles(group, c.CW_FAULT_RESET, reset, 0.5, hold)
    run_cycles(group, c.CW_DISABLE_VOLTAGE, _all_in(c.SWITCH_ON_DISABLED), 0.5, hold)
    for cw, want in ((c.CW_SHUTDOWN, c.READY), (c.CW_SWITCH_ON, c.SWITCHED_ON),
                     (c.CW_ENABLE_OPERATION, c.OPERATION_ENABLED)):
        hold = group.positions()
        if not run_cycles(group, cw, _all_in(want), 1.0, hold):
            snap = group.snapshot()
            bad = {nid: st.cia402_state for nid, st in snap.items() if st.cia402_state != want}
            raise DriveError(f'drives did not reach {want}: {bad}')
    return group.positions()


def reconfigure_reset(group: DriveGroup) -> None:
    """Configure from scratch the drives that reset since they were configured.

    A drive that resets loses what the master configured (0x1016, 0x6007, PDO maps, 0x60C2, the
    mode) and, with an incremental encoder, its homing: one whose position actual is now out of
    reach of the last one the master knew is refused.

    Raises
    ------
    DriveError
        Naming the drive whose position jumped (re-home it first), or from the configuration.
    """
    from cdpc_ros.canopen_master.configure import DriveSdo
    with group.watch.hold_lock:     # a hold by SDO under way ends first: one SDO client
        reset = group.watch.reset_since_configured()
        known = group.snapshot()
        for nid in reset:
            at = DriveSdo(group.nodes[nid], nid).read(c.POSITION_ACTUAL)
            last = known[nid].position
            reach = group.reach[nid](0.0) if nid in group.reach else 0.0
            if abs(at - last) > reach:
                raise DriveError(f'drive {nid} reset and its position actual is {at} counts, '
                                 f'{at - last:+d} from the last known one (within {reach:.0f}): '
                                 'its homing is lost; re-home it, then recover')
        if reset:
            group.configure(reset)
            for nid in reset:            # its heartbeat starts with its 0x1017
                try:
                    group.nodes[nid].nmt.wait_for_heartbeat(timeout=group.heartbeat_timeout)
                except canopen.nmt.NmtError:
                    pass                 # named by the caller's heartbeat check


def quick_stop(group: DriveGroup, targets: Mapping[int, float] | None = None,
               timeout: float = 1.0) -> list[int]:
    """Quick stop (transition 11) every drive that answers until it is at rest.

    Returns the node ids of the drives still in OPERATION ENABLED or silent.
    """
    alive = set(group.alive())
    last = {}

    def stopped(snap):
        done = True
        for nid, st in snap.items():
            if nid not in alive:
                continue
            moving = st.velocity != 0 if group.has_velocity[nid] else \
                last.get(nid, st.position) != st.position
            last[nid] = st.position
            if st.cia402_state == c.OPERATION_ENABLED or moving:
                done = False
        return done

    try:
        run_cycles(group, c.CW_QUICK_STOP, stopped, timeout, targets)
    except can.CanError as err:
        group.report_bus_error(f'CAN bus error on send: {err}')
    snap = group.snapshot()
    stopped(snap)
    return sorted(nid for nid, st in snap.items()
                  if nid not in alive or st.cia402_state == c.OPERATION_ENABLED)


def hold_by_sdo(group: DriveGroup, nids: list[int]) -> list[str]:
    """Stop drives that no longer obey PDOs (NMT STOPPED or PRE-OPERATIONAL) by SDO.

    Each gets NMT pre-operational (a STOPPED drive answers no SDO), then its target (0x607A) set
    to its position actual and the quick-stop controlword, so that an NMT start by anyone finds
    nothing to move to. Returns the problems met, each naming the drive; never raises.
    """
    from cdpc_ros.canopen_master.configure import DriveSdo
    problems = []
    for nid in nids:
        node = group.nodes[nid]
        try:
            node.nmt.send_command(0x80)
            sdo = DriveSdo(node, nid)
            sdo.write(c.TARGET_POSITION, sdo.read(c.POSITION_ACTUAL))
            sdo.write(c.CONTROLWORD, c.CW_QUICK_STOP)
        except (can.CanError, DriveError) as err:
            problems.append(f'drive {nid}: not held by SDO: {err}')
    return problems


def hold_deaf(group: DriveGroup, log: Callable[[str, str, float], None]) -> None:
    """:func:`hold_by_sdo`, in a thread, the drives whose heartbeat says not OPERATIONAL.

    For every cycle of a quick stop, which must not wait for SDO answers: a drive is held once
    until its heartbeat says OPERATIONAL again (``group.watch.held``); a hold decided before an
    :func:`enable` began is not carried out. Problems go to ``log('error', text, 0.0)``.
    """
    watch, nids = group.watch, []
    enables = watch.enables          # no lock here: the cycle never waits for a hold's SDO
    for nid in group.nodes:
        state = watch.nmt_state(nid)
        if state == OPERATIONAL:
            watch.held.discard(nid)
        elif state is not None and nid not in watch.held:
            watch.held.add(nid)
            nids.append(nid)
    if not nids:
        return

    def hold():
        with watch.hold_lock:
            if watch.enables != enables:
                return
            problems = hold_by_sdo(group, nids)
        for problem in problems:
            log('error', problem, 0.0)
    threading.Thread(target=hold, name='cdpc-hold-by-sdo').start()


def disable(group: DriveGroup, targets: Mapping[int, float] | None = None) -> list[int]:
    """Disable voltage (transitions 9, 12) until every drive is SWITCH ON DISABLED.

    Returns the node ids of the drives that are not.
    """
    try:
        run_cycles(group, c.CW_DISABLE_VOLTAGE, _all_in(c.SWITCH_ON_DISABLED, c.FAULT),
                   DISABLE_TIMEOUT, targets)
    except can.CanError as err:
        group.report_bus_error(f'CAN bus error on send: {err}')
    return sorted(nid for nid, st in group.snapshot().items()
                  if st.cia402_state not in (c.SWITCH_ON_DISABLED, c.FAULT))


def goodbye(group: DriveGroup, targets: Mapping[int, float] | None = None) -> list[str]:
    """End the master in order: every exit of the bridge runs it.

    In order: quick stop; disable; clear each drive's 0x1016:01 (a planned goodbye is not a lost
    master); NMT pre-operational for every drive; the master's heartbeat stops. Returns the
    problems met, each naming the drive; never raises.
    """
    problems = []
    if group.network is None:
        return problems
    left = quick_stop(group, targets)
    if left:
        problems.append(f'drive(s) {left} did not quick-stop (no heartbeat, or still enabled)')
    left = disable(group, targets)
    if left:
        problems.append(f'drive(s) {left} are not SWITCH ON DISABLED')
    from cdpc_ros.canopen_master.configure import DriveSdo

    alive = set(group.alive())
    for nid, node in group.nodes.items():
        if nid not in alive:
            problems.append(f'drive {nid} sends no heartbeat: its master supervision (0x1016) '
                            'was not cleared; it will act on 0x6007 when it sees the master lost')
            continue
        try:
            DriveSdo(node, nid).write(c.CONSUMER_HEARTBEAT_TIME, 0, 1, optional=True)
        except DriveError as err:
            problems.append(str(err))
    for nid, node in group.nodes.items():
        try:
            node.nmt.send_command(0x80)       # enter PRE-OPERATIONAL
        except can.CanError as err:
            problems.append(f'drive {nid}: NMT pre-operational not sent: {err}')
    group.end_heartbeat()
    return problems


def wait_for_drives(group: DriveGroup) -> None:
    """Wait for a boot-up or heartbeat of every drive of ``group``; reset a silent one once.

    A drive seen since the bus opened passes at once; one heard within 0.5 s too; a silent one
    gets an NMT reset communication and boot_timeout to boot up.

    Raises
    ------
    DriveNotResponding
        Naming the drives that sent nothing.
    """
    missing = []
    boot = group.master.boot_timeout
    for nid, node in group.nodes.items():
        if node.nmt.timestamp is not None:   # boot-up or heartbeat seen since open()
            continue
        try:
            node.nmt.wait_for_heartbeat(timeout=min(boot, 0.5))
            continue
        except canopen.nmt.NmtError:
            pass
        # reset communication: a present drive boots up. The boot-up is caught by a
        # callback armed before the reset (NmtMaster.wait_for_bootup starts listening only
        # after the command, and misses a drive that answers at once)
        booted = group.booted[nid]
        booted.clear()
        node.nmt.send_command(0x82)
        if not booted.wait(boot):
            missing.append(nid)
    if missing:
        raise DriveNotResponding(
            f'no boot-up or heartbeat from drive node id(s) {missing} within {boot} s on '
            f'{group.master.interface}:{group.master.channel} (check power, wiring, '
            'termination, node ids and bitrate)')
