# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated hardware: three simulated CiA 402 drives on the CAN bus and the MuJoCo plant.

The drives' actual positions (counts) turn into winch pay-outs through the counts, gear and sign
of drives.yaml and the winch drum radius of crane.yaml; the plant's cable tensions come back as
each drive's torque actual (0x6077, per mille of its rated torque), so that the motor bridge's
``cdpc/winch_states`` efforts are the plant's. Nothing here uses cdpc_ros.model: the power-on pose
is found by the plant itself.

Time: ``lockstep`` advances the plant one CSP cycle at every SYNC frame (figures that do not depend
on the machine's load, for tests); otherwise a thread advances it in real time, and the drives
move continuously on its clock, each interpolating its target over the CSP cycle as a real drive
does (SimulatedDrive.advance), however the SYNC frames arrive.
"""

import contextlib
import threading
import time

import numpy as np

from cdpc_ros.canopen_master.config import read_drives_yaml
from cdpc_ros.sim.drives import frame_time, SimulatedDrives
from cdpc_ros.sim.plant import Plant
from cdpc_ros.sim.plant_model import PlantConfig
from cdpc_ros.sim.timing import SimTiming

#: How often the real-time thread advances the plant (s). Each wake costs this process about
#: 0.15 ms of CPU (this machine: the sleep, the drives' motion and a ramp of MuJoCo steps), but a
#: plant that trails the drives by a CSP cycle (a 5 ms wake) reads positions the drives reached
#: after a SYNC it has not got to: the cables jerk and spike. 2 ms is under half the shortest
#: cycle (200 Hz).
REALTIME_STEP = 0.002
#: How finely an advance samples the drives' continuous motion (s of plant time): a late wake
#: (a busy machine) is sampled at this step, not in one piece. Between SYNCs a drive moves at a
#: constant velocity (SimulatedDrive.advance), which the plant's linear ramp follows exactly.
SUBSTEP = 0.002
#: Longest advance (s): a process stalled for longer loses plant time instead.
MAX_ADVANCE = 0.1
#: Without a SYNC for this long (s) the plant runs on by the wall clock alone (a master lost or
#: stopped); until then it runs at most one CSP period past the last SYNC handled.
SYNC_HOLD = 0.1


class SimulatedCrane:
    """Drives and plant together (see the module docstring).

    Parameters
    ----------
    plant_cfg : PlantConfig
    configs : list of DriveConfig
        The drives' units (drives.yaml).
    channel, interface : str
        The CAN bus of the drives.
    home : (float, float, float)
        Payload x, y and platform height (m) near which the crane powers on.
    payload_mass : float
        (kg)
    max_velocity, max_acceleration : float
        The drives' own tracking limits (rad/s, rad/s^2 at the winch): above the crane's
        planned winch limits, which the motor bridge keeps, as a real drive's are.
    lockstep : bool
        Advance the plant one cycle per SYNC instead of in real time.
    """

    def __init__(self, plant_cfg, configs, channel, interface='udp_multicast',
                 home=(0.0, 1.4, 2.4), payload_mass=0.0, max_velocity=42.0,
                 max_acceleration=800.0, lockstep=False, on_event=None):
        self.configs = list(configs)
        self.cfg = plant_cfg
        self.plant = self._power_on(plant_cfg, home, payload_mass)
        self._lock = threading.Lock()
        self._tensions = self.plant.tensions.tolist()   # of the last step, for the TPDOs
        self._stale = False     # the plant stepped since self._tensions were read
        scale = min(abs(cfg.counts_per_rad) for cfg in self.configs)
        counts = [cfg.to_counts(s / r) for cfg, s, r in
                  zip(self.configs, self.plant.payouts, plant_cfg.winch_radius)]
        self.drives = SimulatedDrives(channel, [c.node_id for c in self.configs], counts,
                                      max_velocity=scale * max_velocity,
                                      max_acceleration=scale * max_acceleration,
                                      interface=interface, on_event=on_event)
        for cfg, drive in zip(self.configs, self.drives.drives.values()):
            drive.torque_source = self._torque_of(cfg)
        self.lockstep = lockstep
        self.steps = 0
        self.longest_gap = 0.0      # longest time between two real-time advances (s)
        self.held = 0               # real-time advances held back to wait for a late SYNC
        self.timing = SimTiming()   # how late this process ran (SYNC handling, plant advances)
        self._sync_time = None      # time.monotonic() of the last SYNC frame (its stamp)
        self._stop = threading.Event()
        self._thread = None
        if lockstep:
            self.drives.network.subscribe(0x80, self._on_sync)   # after the drives' own
        else:
            for drive in self.drives.drives.values():
                drive.continuous = True      # they move on the plant's clock between SYNCs
            self.drives.network.subscribe(0x80, self._on_sync_time)
            self._thread = threading.Thread(target=self._run, name='cdpc-plant', daemon=True)

    @staticmethod
    def _power_on(cfg, home, payload_mass):
        """Return the plant at rest near home: pay-outs from the cables' lengths there, settled."""
        hx, hy = cfg.hoist_point
        ex, ey, py = home
        plant = Plant(cfg, payload_mass, (ex - hx, py, 0.0, max(py + hy - ey, 0.05)))
        weight = (plant.model.body_subtreemass[plant.model.body('platform').id]) * 9.81
        lengths = plant.data.ten_length - np.array(cfg.tendon_offsets())
        plant.set_payouts(lengths - weight / 3.0 / np.array(cfg.stiffness))
        plant.settle()
        return plant

    def _torque_of(self, cfg):
        """Torque actual of a drive: its cable's tension on the winch drum, at the motor."""
        index = self.configs.index(cfg)
        # per mille of rated torque per N: the tension on the winch drum (N m at the winch),
        # through the gear, signed as the drive counts
        radius = self.cfg.winch_radius[index]
        per_newton = cfg.sign * radius / (cfg.gear_ratio * cfg.rated_torque) * 1e3

        def torque(drive):
            return self.tensions()[index] * per_newton
        return torque

    def tensions(self):
        """Return the plant's cable pulls at its last step (N), read once per step.

        A TPDO reads them at each SYNC, the plant steps up to a thousand times between two:
        they are read when asked for, not at every step. The bus thread that asks never waits
        for the plant: while another thread holds it (an advance, or steady_payload's seconds of
        settling) the last ones read are sent, as a drive's torque actual trails its current.
        """
        if self._stale and self._lock.acquire(blocking=False):
            try:
                self._tensions, self._stale = self.plant.tensions.tolist(), False
            finally:
                self._lock.release()
        return self._tensions

    def payouts(self):
        """Return the winches' pay-outs (m) from the drives' actual positions."""
        return np.array([cfg.to_rad(drive.position) * r for cfg, drive, r in
                         zip(self.configs, self.drives.drives.values(), self.cfg.winch_radius)])

    def _on_sync(self, can_id, data, timestamp):
        drive = next(iter(self.drives.drives.values()))
        dt = drive.cycle_time(time.monotonic())
        if dt <= 0:
            return
        with self._lock:
            self.advance(self.payouts(), dt)

    def _on_sync_time(self, can_id, data, timestamp):
        now = time.monotonic()
        self._sync_time = frame_time(timestamp, now)
        drive = next(iter(self.drives.drives.values()))
        self.timing.sync(self._sync_time, now, drive.cycle_time(now))

    def horizon(self, now):
        """Return the time the real-time plant may advance to.

        The bus's clock, not this process's: at most one CSP period past the last SYNC frame
        (by its receive stamp), so that a SYNC this process handles late (the machine is busy)
        is latched by the drives before the plant moves past it, as hardware would. Without
        SYNC frames for SYNC_HOLD the wall clock.
        """
        synced = self._sync_time
        if synced is None or now - synced > SYNC_HOLD:
            return now
        drive = next(iter(self.drives.drives.values()))
        return min(now, synced + drive.cycle_time(now))

    def _run(self):
        last = woke = time.monotonic()
        drive = next(iter(self.drives.drives.values()))
        while not self._stop.is_set():
            time.sleep(REALTIME_STEP)   # a third of an Event wait's CPU per wake
            wall = time.monotonic()
            self.timing.advance(wall - woke, drive.cycle_time(wall))
            woke = wall
            now = self.horizon(wall)
            if now <= last:
                self.held += 1
                continue
            self.longest_gap = max(self.longest_gap, now - last)
            # the drives' motion sampled every SUBSTEP, the plant ramped between the samples
            start = last
            pieces = max(1, int((now - start) / SUBSTEP + 0.5))    # each at most 1.5 SUBSTEP
            for k in range(1, pieces + 1):
                t = start + (now - start) * k / pieces
                if t <= last:
                    continue              # a drive's latch took the drives past this sample
                t = self._drives_to(t)
                with self._lock:
                    self.advance(self.payouts(), t - last)
                last = t

    def _drives_to(self, t):
        """Move every drive to time ``t``, or on to the latest SYNC a drive latched; that time.

        A drive latches a SYNC at the frame's time (its own thread), moving itself there; the
        others' latches of the same SYNC come after it. A plant that took the pay-outs then would
        take them at different times: the cable loop's two strands out of step turn its drum and
        the hoist (a jolt of the payload). Every drive is moved to the latched time first, as
        its own latch will move it (a drive never moves back: see CspAxis.advance).
        """
        drives = self.drives.drives.values()
        for d in drives:
            d.advance(t)
        ahead = min(max((d.advanced or t) for d in drives), time.monotonic())
        if ahead > t + 1e-6:
            for d in drives:
                d.advance(ahead)
            return ahead
        return t

    def advance(self, payouts, duration):
        """Advance the plant by duration (s) to the given pay-outs (m), ramped over it.

        The springs' rest lengths move linearly from the last pay-outs at every timestep of the
        plant: a late advance (a busy machine) is a ramp, not a step of the cables. Rest lengths
        held for longer than a timestep make a staircase that rings the loop drum's mode against
        the strands (253 Hz for the default crane with an empty hook): the strands go slack and
        spike.

        The plant's time follows the advances exactly (:meth:`Plant.advance`).
        """
        self.steps += 1
        if self.plant.advance(payouts, min(duration, MAX_ADVANCE)):
            self._stale = True

    def set_payload_mass(self, mass):
        """Set the payload on the hook (kg): a gripper."""
        with self._lock:
            self._stale = True
            self.plant.set_payload_mass(mass)

    def steady_payload(self):
        """Still the payload's swing (:meth:`Plant.steady_payload`), under the plant's lock."""
        with self._lock:
            self._stale = True
            return self.plant.steady_payload()

    def measured(self):
        """(time, payload xy, platform xy, theta, tensions) of the plant, under its lock."""
        with self._lock:
            p, th = self.plant.pose
            return self.plant.time, self.plant.payload, p, th, self.plant.tensions

    def boot(self):
        """Power the drives on and start the plant's clock."""
        self.drives.boot()
        if self._thread is not None:
            self._thread.start()

    def close(self):
        """Stop the plant and the drives."""
        self._stop.set()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.drives.close()


@contextlib.contextmanager
def lockstep_with_master(cfg, configs, channel, home=(0.0, 1.2, 2.4), payload_mass=5.0,
                         rate=200.0, interface='inline', master_options=None):
    """Run a SimulatedCrane in lockstep with the bridge's master in this process, drives enabled.

    Yields ``(sim, master, held)``: ``held`` maps each node id to its drive's position (counts)
    when enabled. Both are closed on exit. Each SYNC the master sends advances the plant by one
    CSP cycle. On ``inline`` (the default) that happens before the master's send returns, with
    no receive thread between them; ``virtual`` hands every frame to a receive thread.
    ``master_options`` are further MasterConfig fields.
    """
    from cdpc_ros.canopen_master.config import MasterConfig
    from cdpc_ros.canopen_master.master import WinchDrives

    sim = SimulatedCrane(cfg, configs, channel, interface, home=home, payload_mass=payload_mass,
                         lockstep=True)
    master = WinchDrives(configs, MasterConfig(interface=interface, channel=channel, rate=rate,
                                               boot_timeout=3.0, **(master_options or {})))
    try:
        sim.boot()
        master.open()
        master.wait_for_drives()
        master.configure()
        yield sim, master, master.enable()
    finally:
        master.close()
        sim.close()


__all__ = ['lockstep_with_master', 'PlantConfig', 'read_drives_yaml', 'SimulatedCrane']
