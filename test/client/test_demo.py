# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""make demo's scenario, headless: three nodes, simulated drives, bag, table and plots."""

import json
import math
import os
import subprocess
import sys

import pytest

from cdpc_ros.paths import default_crane, simulation_rate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RATE = simulation_rate()          # the demo's control rate (Hz)
T_MAX = default_crane().t_max     # N: cables.t_max of config/crane.yaml


def run_demo(out, *args):
    """Run the demo (its own process, as `make demo`); return its JSON results and output."""
    res = subprocess.run([sys.executable, '-m', 'cdpc_ros.client.demo', '--out', str(out),
                          '--json', str(out / 'results.json'), *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    with open(out / 'results.json', encoding='utf-8') as f:
        return json.load(f), res.stdout


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    return run_demo(tmp_path_factory.mktemp('demo'))


@pytest.fixture(scope='module')
def frozen_planner(tmp_path_factory):
    return run_demo(tmp_path_factory.mktemp('frozen'), '--masses', '5', '--runs', 'exact:zv',
                    '--freeze-planner', '6', '0.5')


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
    played = sum(r['played_cycles'] for r in results['results'])
    assert f"at 0 of {played} SYNCs of the pick-and-places" in stdout
    late = sum(r['late_syncs'] for r in results['results'])
    assert f"; {late} SYNCs sent more than 3/4 of a cycle late" in stdout


def test_every_sync_of_every_run_sent_the_drives_the_planned_trajectory(demo):
    """Read on the CAN bus by a sniffer: each pick-and-place's SYNCs, as many as its duration
    has cycles, and at none a target more than 1e-4 rad off the trajectory's sample."""
    results, stdout = demo
    # the sniffer's record is whole: the kernel dropped none of the frames it was sent
    assert results['bridge']['sniffer_frames_lost'] == 0, results['bridge']
    assert 'the sniffer lost 0 frames' in stdout
    for r in results['results']:
        assert abs(r['played_cycles'] - r['cycle_s'] * RATE) < 0.02 * r['cycle_s'] * RATE, r
        assert r['held_back_cycles'] == 0, r


def test_each_run_reports_how_late_the_simulated_crane_ran(demo):
    """The simulated crane's own count of the run: a SYNC every cycle of the run's time window
    (within the time the calls that bracket it take), at least the SYNCs the sniffer saw
    carry the trajectory, and a plant advance every few ms; the summary names the runs in
    which it fell behind."""
    results, stdout = demo
    behind = []
    for k, r in enumerate(results['results'], 1):
        sim = r['sim']
        assert sim['syncs'] >= r['played_cycles'] > 0, r
        window = r['window'][1] - r['window'][0]
        assert abs(sim['syncs'] - window * RATE) < 0.5 * RATE + 0.02 * window * RATE, r
        assert sim['advances'] > (r['cycle_s'] / 0.01), r
        assert 0 <= sim['syncs_late'] <= sim['syncs'] and sim['sync_delay_max_ms'] >= 0, r
        if sim['syncs_late'] or sim['advances_late']:
            behind.append(k)
    assert ((f'the simulation fell behind in run(s) {behind}' if behind
             else 'the simulation kept time in every run') in stdout)


def test_the_shaped_payload_arrives_on_target_without_swinging(demo):
    """The exact, ZV-shaped run on the plant: at most 0.5 mm from the place point and 0.5 mm of
    sway over the place dwell, and no shaped run pulls a cable above t_max.

    The plan itself leaves 0.04 mm and 0.05 mm (docs/results.md); unshaped the payload swings
    by 22 mm, uncompensated it lands 9 mm off. The bound leaves room for the simulation's own
    lateness on a loaded machine (the ``sim`` figures: its plant's advances up to 13 ms apart).
    """
    results, _ = demo
    run = next(r for r in results['results'] if (r['mode'], r['shaping']) == ('exact', 'zv'))
    assert run['plant_error_at_place_mm'] <= 0.5, run
    assert run['residual_sway_mm'] <= 0.5, run
    for r in results['results']:
        if r['shaping'] != 'none':
            assert r['max_tension_N'] <= T_MAX, r


def test_icr_places_closer_than_none_by_the_controllers_estimate(demo):
    """The icr compensation's estimate at the place is closer than no compensation's."""
    results, _ = demo
    by = {(r['mode'], r['shaping']): r for r in results['results']}
    assert by['icr', 'zv']['estimate_error_at_place_mm'] < \
        by['none', 'zv']['estimate_error_at_place_mm']


def test_bag_holds_every_topic(demo):
    results, _ = demo
    counts = results['bag_counts']
    for topic in ('/cdpc/motor_commands_planned', '/cdpc/planned_trajectory', '/cdpc/winch_states',
                  '/cdpc/cable_lengths',
                  '/cdpc/platform_pose', '/cdpc/payload_target', '/cdpc/payload_estimate',
                  '/cdpc/motion_status', '/cdpc/markers', '/cdpc/payload_mass', '/diagnostics',
                  '/cdpc/payload_measured', '/cdpc/platform_measured',
                  '/cdpc/cable_tensions_measured', '/tf', '/tf_static'):
        assert counts.get(topic, 0) > 0, topic
    # the control-rate streams: the bridge's winch states at every SYNC, the kinematics'
    # commands at every control cycle it ran (a late loop skips cycles: fewer, never more)
    span = results['elapsed_s']
    assert counts['/cdpc/motor_commands_planned'] > 0.5 * RATE * span
    assert counts['/cdpc/winch_states'] > 0.5 * RATE * span
    assert counts['/cdpc/motor_commands_planned'] < 1.1 * counts['/cdpc/winch_states']
    # the plant's instruments at 100 Hz
    assert counts['/cdpc/payload_measured'] > 0.5 * 100 * span
    # the monitors at 50 Hz (monitor_decimation: the rate / 50)
    ratio = counts['/cdpc/motor_commands_planned'] / counts['/cdpc/payload_target']
    assert abs(ratio - RATE / 50) < 0.5


def test_the_bags_tf_puts_the_payload_where_the_node_said(demo):
    """/tf composed (cdpc_base -> cdpc_platform -> cdpc_payload) against cdpc/payload_target
    of the same stamp, and the plant's sim/ tree against cdpc/payload_measured."""
    from cdpc_ros.client.plots import read_bag

    results, _ = demo
    data = read_bag(results['bag'], ['/tf', '/tf_static', '/cdpc/payload_target',
                                     '/cdpc/payload_measured'])
    static = {t.child_frame_id: t.header.frame_id for _, m in data['/tf_static']
              for t in m.transforms}
    assert static['cdpc_base'] == 'world' and static['cdpc_hoist'] == 'cdpc_platform'

    def stamp(h):
        return (h.stamp.sec, h.stamp.nanosec)

    def composed(prefix):
        """{stamp: payload xy in cdpc_base} of one tree, composed by hand."""
        out = {}
        for _, m in data['/tf']:
            by = {t.child_frame_id: t for t in m.transforms}
            plat, pay = by.get(prefix + 'cdpc_platform'), by.get(prefix + 'cdpc_payload')
            if plat is None or pay is None:
                continue
            r = plat.transform.rotation
            theta = 2.0 * math.atan2(r.z, r.w)
            c, s = math.cos(theta), math.sin(theta)
            lx, ly = pay.transform.translation.x, pay.transform.translation.y
            out[stamp(plat.header)] = (plat.transform.translation.x + c * lx - s * ly,
                                       plat.transform.translation.y + s * lx + c * ly)
        return out

    for prefix, topic in (('', '/cdpc/payload_target'), ('sim/', '/cdpc/payload_measured')):
        tf = composed(prefix)
        points = {stamp(m.header): (m.point.x, m.point.y) for _, m in data[topic]}
        common = set(tf) & set(points)
        assert len(common) > 0.5 * len(points), (prefix, len(common), len(points))
        worst = max(math.dist(tf[k], points[k]) for k in common)
        assert worst < 1e-9, (prefix, worst)


def test_plots_are_written(demo):
    results, _ = demo
    for png in results['plots']:
        assert os.path.getsize(png) > 10_000
        with open(png, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'


def test_a_planner_frozen_during_the_motion_changes_nothing_the_drives_get(frozen_planner):
    """The kinematics node stopped (SIGSTOP) for 0.5 s, 6 s into the pick-and-place: the goal
    succeeds (the demo ends well), the bus carried the planned trajectory at every SYNC of the
    run, and the payload arrives as in an undisturbed run (the test above: the same 5 kg and
    bounds)."""
    results, stdout = frozen_planner
    (run,) = results['results']
    assert 0.5 <= run['frozen_s'] < 1.0, run          # under the bridge's planner_timeout
    assert 'the kinematics node stopped (SIGSTOP) in each pick-and-place' in stdout
    assert abs(run['played_cycles'] - run['cycle_s'] * RATE) < 0.02 * run['cycle_s'] * RATE
    assert run['held_back_cycles'] == 0, run
    assert run['plant_error_at_place_mm'] <= 0.5, run
    assert run['residual_sway_mm'] <= 0.5, run
