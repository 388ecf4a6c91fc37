# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""make demo's scenario, headless: three nodes, simulated drives, bag, table and plots."""

import json
import math
import os
import subprocess
import sys

import pytest

from cdpc_ros.paths import simulation_rate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RATE = simulation_rate()          # the demo's control rate (Hz)
#: Held-back bridge cycles of a run up to which its sway and placing are judged (0.1 s).
HELD_BACK_JUDGED = round(0.1 * RATE)


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    res = subprocess.run([sys.executable, '-m', 'cdpc_ros.client.demo', '--out', str(out),
                          '--json', str(out / 'results.json')], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    with open(out / 'results.json', encoding='utf-8') as f:
        return json.load(f), res.stdout


def test_table_values(demo):
    """The figures of every run, from the plant's instruments and the controller's estimate."""
    results, stdout = demo
    by = {(r['mode'], r['shaping']): r for r in results['results']}
    print(stdout[stdout.index('[demo] results'):])
    assert set(by) == {('exact', 'zv'), ('icr', 'zv'), ('none', 'zv'), ('exact', 'none')}
    # the controller's own estimate (forward model of the measured winch angles): the
    # compensation as the model sees it
    assert by['exact', 'zv']['estimate_error_at_place_mm'] < 0.5
    assert by['none', 'zv']['estimate_error_at_place_mm'] > \
        10 * by['exact', 'zv']['estimate_error_at_place_mm']
    for r in by.values():
        # the plant measured something at the place, within the frame, with taut cables at times
        assert math.isfinite(r['plant_error_at_place_mm']) and r['plant_error_at_place_mm'] < 300
        assert math.isfinite(r['residual_sway_mm']) and r['residual_sway_mm'] >= 0
        assert 0 < r['max_tension_N'] < 2000
        assert 0 < r['max_parasitic_deg'] < 5
        assert abs(r['period_ms_median'] - 1e3 / RATE) < 0.1e3 / RATE
        # the 0.5 s place dwell, seen through cdpc/motion_status (10 Hz and on change, latched
        # depth 1: a loaded machine's recorder can miss the first status of the dwell)
        assert 0.2 < r['dwell_s'] < 0.6 and r['cycle_s'] > 5
    # shaping costs cycle time, within the 25 %
    assert by['exact', 'zv']['cycle_s'] > by['exact', 'none']['cycle_s']
    assert by['exact', 'zv']['cycle_s'] < 1.25 * by['exact', 'none']['cycle_s']
    assert 'compensation | shaping' in stdout
    bridge = results['bridge']
    assert bridge['cycles'] > RATE * 4 * 15
    assert 0 <= bridge['catch_up_cycles'] < bridge['cycles']
    assert f"{bridge['catch_up_cycles']} of {bridge['cycles']} SYNC cycles" in stdout
    # the runs' held-back cycles are the bridge's, counted between the runs
    held = [r['held_back_cycles'] for r in results['results']]
    assert all(h >= 0 for h in held) and sum(held) <= bridge['catch_up_cycles']


def test_shaped_sway_where_the_winches_kept_to_the_plan(demo):
    """The exact, ZV-shaped run leaves under 3 mm of sway at the place, measured on the plant.

    Judged only on a run where the bridge held back at most HELD_BACK_JUDGED cycles (a tenth of
    a second of the run): a held-back cycle is a stretch where the winches left the shaped
    profile (a command late beyond the bridge's jitter buffer, on a machine too busy to run the
    five processes in real time), and what a run with many leaves measures the machine, not the
    shaping. Such a run is reported as an expected failure with its figures; the plan's own
    sway, without timing, is test_sim's (replayed through the CANopen master and the drives in
    lockstep).
    """
    results, _ = demo
    run = next(r for r in results['results'] if (r['mode'], r['shaping']) == ('exact', 'zv'))
    if run['held_back_cycles'] > HELD_BACK_JUDGED:
        pytest.xfail(f"{run['held_back_cycles']} cycles of the exact, ZV-shaped run held back "
                     f"by the winch limits: sway {run['residual_sway_mm']:.2f} mm")
    assert run['residual_sway_mm'] < 3.0


def test_icr_places_closer_than_none_by_the_controllers_estimate(demo):
    """The icr compensation's estimate at the place is closer than no compensation's."""
    results, _ = demo
    by = {(r['mode'], r['shaping']): r for r in results['results']}
    assert by['icr', 'zv']['estimate_error_at_place_mm'] < \
        by['none', 'zv']['estimate_error_at_place_mm']


def test_bag_holds_every_topic(demo):
    results, _ = demo
    counts = results['bag_counts']
    for topic in ('/cdpc/motor_commands', '/cdpc/winch_states', '/cdpc/cable_lengths',
                  '/cdpc/platform_pose', '/cdpc/payload_target', '/cdpc/payload_estimate',
                  '/cdpc/motion_status', '/cdpc/markers', '/cdpc/payload_mass', '/diagnostics',
                  '/cdpc/payload_measured', '/cdpc/platform_measured',
                  '/cdpc/cable_tensions_measured'):
        assert counts.get(topic, 0) > 0, topic
    # the control-rate streams: the bridge's winch states at every SYNC, the kinematics'
    # commands at every control cycle it ran (a late loop skips cycles: fewer, never more)
    span = results['elapsed_s']
    assert counts['/cdpc/motor_commands'] > 0.5 * RATE * span
    assert counts['/cdpc/winch_states'] > 0.5 * RATE * span
    assert counts['/cdpc/motor_commands'] < 1.1 * counts['/cdpc/winch_states']
    # the plant's instruments at 100 Hz
    assert counts['/cdpc/payload_measured'] > 0.5 * 100 * span
    # the monitors at 50 Hz (monitor_decimation: the rate / 50)
    ratio = counts['/cdpc/motor_commands'] / counts['/cdpc/payload_target']
    assert abs(ratio - RATE / 50) < 0.5


def test_plots_are_written(demo):
    results, _ = demo
    for png in results['plots']:
        assert os.path.getsize(png) > 10_000
        with open(png, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'
