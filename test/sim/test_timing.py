# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated crane's time: how late it ran, and the drives' positions its plant takes."""

import time

import pytest

from cdpc_ros.sim.timing import SimTiming


def test_late_syncs_and_advances_are_counted_against_the_cycle_and_reset_by_a_report():
    timing = SimTiming()
    cycle = 0.005
    for arrived, handled in ((10.000, 10.001), (10.005, 10.008), (10.010, 10.0124)):
        timing.sync(arrived, handled, cycle)      # 1 ms, 3 ms (> 2.5 ms), 2.4 ms
    timing.sync(10.020, 10.019, cycle)            # a stamp after its handling: no delay
    for gap in (0.002, 0.0021, 0.0061, 0.005):    # one more than a cycle apart
        timing.advance(gap, cycle)
    report = timing.report()
    assert report['syncs'] == 4 and report['syncs_late'] == 1
    assert report['sync_delay_max_ms'] == pytest.approx(3.0)
    assert report['advances'] == 4 and report['advances_late'] == 1
    assert report['advance_gap_max_ms'] == pytest.approx(6.1)
    assert timing.report() == {'syncs': 0, 'syncs_late': 0, 'sync_delay_max_ms': 0.0,
                               'advances': 0, 'advances_late': 0, 'advance_gap_max_ms': 0.0}
    timing.sync(1.0, 1.01, cycle)
    assert timing.report(reset=False)['syncs'] == 1 and timing.report()['syncs'] == 1


def test_the_crane_times_a_sync_from_the_frames_receive_stamp():
    pytest.importorskip('mujoco')
    from cdpc_ros.canopen_master.config import read_drives_yaml
    from cdpc_ros.paths import config_path
    from cdpc_ros.sim.crane import SimulatedCrane
    from cdpc_ros.sim.plant_model import PlantConfig

    cfg = PlantConfig.from_yaml(config_path('crane.yaml'))
    sim = SimulatedCrane(cfg, read_drives_yaml(config_path('drives_sim.yaml')),
                         f'cdpc_sim_timing_{time.monotonic_ns()}', 'virtual', payload_mass=0.0)
    try:
        sim.timing.report()
        # a SYNC the kernel received 20 ms before this process handled it (a busy machine)
        sim._on_sync_time(0x80, b'', time.time() - 0.020)
        report = sim.timing.report()
        assert report['syncs'] == 1
        assert 19.0 < report['sync_delay_max_ms'] < 500.0
    finally:
        sim.close()


def test_the_plant_takes_every_drives_position_of_one_time_after_one_latched_a_sync():
    """One drive latched a SYNC 12 ms after the plant's last sample (its own thread: it moved
    itself there); the others' latches are still to come. The plant's next sample moves every
    drive on to that time, each as far as its own motion goes in 12 ms (1000 counts/s: 12
    counts), so that the cable loop's two strands are never taken at different times."""
    pytest.importorskip('mujoco')
    from cdpc_ros.canopen_master import cia402 as c
    from cdpc_ros.canopen_master.config import read_drives_yaml
    from cdpc_ros.paths import config_path
    from cdpc_ros.sim.crane import SimulatedCrane
    from cdpc_ros.sim.plant_model import PlantConfig

    cfg = PlantConfig.from_yaml(config_path('crane.yaml'))
    sim = SimulatedCrane(cfg, read_drives_yaml(config_path('drives_sim.yaml')),
                         f'cdpc_sim_latch_{time.monotonic_ns()}', 'virtual', payload_mass=0.0)
    try:
        drives = list(sim.drives.drives.values())
        t0 = time.monotonic() - 1.0
        for d in drives:                 # each moving at 1000 counts/s on its own clock
            d._set_state(c.OPERATION_ENABLED)
            d.advance(t0)
            d.velocity, d._aim = 1000.0, (1000.0, t0 + 1.0, 0.5)
            d.target = int(d.position) + 12
        start = [d.position for d in drives]
        drives[0].advance(t0 + 0.012)    # its latch of a SYNC at t0 + 12 ms
        assert sim._drives_to(t0 + 0.002) == pytest.approx(t0 + 0.012)
        assert [d.position - s for d, s in zip(drives, start)] == pytest.approx([12.0] * 3)
        # a sample with no latch ahead of it moves every drive to the sample's time
        assert sim._drives_to(t0 + 0.015) == t0 + 0.015
        assert [d.position - s for d, s in zip(drives, start)] == pytest.approx([15.0] * 3)
    finally:
        sim.close()
