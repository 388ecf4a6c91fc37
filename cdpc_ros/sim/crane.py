# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated hardware: three simulated CiA 402 drives on the CAN bus and the MuJoCo plant.

The drives' actual positions (counts) turn into winch pay-outs through the counts, gear and sign
of drives.yaml and the winch drum radius of crane.yaml; the plant's cable tensions come back as
each drive's torque actual (0x6077, per mille of its rated torque), so that the motor bridge's
``cdpc/winch_states`` efforts are the plant's. Nothing here uses cdpc_ros.model: the power-on pose
is found by the plant itself.

Time: ``lockstep`` advances the plant one CSP cycle at every SYNC frame (figures that do not depend
on the machine's load, for tests); otherwise a thread advances it in real time, each drive's
position interpolated with its velocity between SYNCs.
"""

import threading
import time

import numpy as np

from ..drives.config import DriveConfig
from ..drives.simulated import SimulatedDrives
from .plant import Plant, PlantConfig

#: How often the real-time thread advances the plant (s).
REALTIME_STEP = 0.002


def read_drives_yaml(path):
    """The DriveConfig of each winch from a drives.yaml (its ``/**`` section)."""
    import yaml

    with open(path, encoding='utf-8') as f:
        p = (yaml.safe_load(f) or {})['/**']['ros__parameters']['drives']
    return [DriveConfig(int(p['node_ids'][i]), int(p['counts_per_revolution'][i]),
                        float(p['gear_ratio'][i]), int(p['sign'][i]), int(p['offset'][i]),
                        float(p['rated_torque'][i])) for i in range(3)]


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
        The drives' tracking limits (rad/s, rad/s^2 at the winch).
    lockstep : bool
        Advance the plant one cycle per SYNC instead of in real time.
    """

    def __init__(self, plant_cfg, configs, channel, interface='udp_multicast',
                 home=(0.0, 1.4, 2.4), payload_mass=0.0, max_velocity=42.0,
                 max_acceleration=400.0, lockstep=False, on_event=None):
        self.configs = list(configs)
        self.cfg = plant_cfg
        self.plant = self._power_on(plant_cfg, home, payload_mass)
        self._tensions = self.plant.tensions     # of the last step, for the drives' TPDOs
        self._lock = threading.Lock()
        scale = min(abs(cfg.counts_per_rad) for cfg in self.configs)
        counts = [cfg.to_counts(s / plant_cfg.winch_radius)
                  for cfg, s in zip(self.configs, self.plant.payouts)]
        self.drives = SimulatedDrives(channel, [c.node_id for c in self.configs], counts,
                                      max_velocity=scale * max_velocity,
                                      max_acceleration=scale * max_acceleration,
                                      interface=interface, on_event=on_event)
        for cfg, drive in zip(self.configs, self.drives.drives.values()):
            drive.torque_source = self._torque_of(cfg)
        self.lockstep = lockstep
        self.steps = 0
        self._stop = threading.Event()
        self._thread = None
        if lockstep:
            self.drives.network.subscribe(0x80, self._on_sync)   # after the drives' own
        else:
            self._thread = threading.Thread(target=self._run, name='cdpc-plant', daemon=True)

    @staticmethod
    def _power_on(cfg, home, payload_mass):
        """The plant at rest near home: pay-outs from the cables' lengths there, settled."""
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

        def torque(drive):
            winch = self._tensions[index] * self.cfg.winch_radius      # N m at the winch
            return cfg.sign * winch / (cfg.gear_ratio * cfg.rated_torque) * 1e3
        return torque

    def payouts(self, now=None):
        """The winches' pay-outs (m) from the drives' positions (interpolated at now)."""
        out = []
        for cfg, drive in zip(self.configs, self.drives.drives.values()):
            counts = drive.position
            if now is not None and drive.last_sync is not None:
                ahead = min(max(now - drive.last_sync, 0.0), drive.cycle_time(now) or 0.0)
                counts += drive.velocity * ahead
            out.append(cfg.to_rad(counts) * self.cfg.winch_radius)
        return np.array(out)

    def _on_sync(self, can_id, data, timestamp):
        drive = next(iter(self.drives.drives.values()))
        dt = drive.cycle_time(time.monotonic())
        if dt <= 0:
            return
        with self._lock:
            self.plant.set_payouts(self.payouts())
            self.plant.step(dt)
            self._tensions = self.plant.tensions
            self.steps += 1

    def _run(self):
        last = time.monotonic()
        while not self._stop.wait(REALTIME_STEP):
            now = time.monotonic()
            with self._lock:
                self.plant.set_payouts(self.payouts(now))
                self.plant.step(min(now - last, 0.05))   # a stalled process does not explode
                self._tensions = self.plant.tensions
                self.steps += 1
            last = now

    def set_payload_mass(self, mass):
        """A gripper: the payload on the hook (kg)."""
        with self._lock:
            self.plant.set_payload_mass(mass)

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


__all__ = ['PlantConfig', 'read_drives_yaml', 'SimulatedCrane']
