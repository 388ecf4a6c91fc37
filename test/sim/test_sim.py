# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The MuJoCo plant (cdpc_ros.sim) against the kinetostatic model it does not use.

The plant is built from crane.yaml alone; cdpc_ros.model here only provides the expected values:
the equilibria it settles to are the model's inverse kinematics (the paper's eqs. 7-9 and 59-65),
its small swing has the period of the linearised pendulum on the compliant hoist point
(motion.swing_period), its energy is conserved without damping, and a slack cable exerts nothing.
"""

import math
import os
import time

from conftest import ROOT
import numpy as np
import pytest

mujoco = pytest.importorskip('mujoco')

from cdpc_ros.model.kinematics import inverse_kinematics  # noqa: E402
from cdpc_ros.model.forward import forward_kinematics  # noqa: E402
from cdpc_ros.planning import trajectory as tj  # noqa: E402
from cdpc_ros.timing.loop import run_to_end  # noqa: E402
from cdpc_ros.planning.motion import Planner, swing_period  # noqa: E402
from cdpc_ros.paths import config_path, default_crane  # noqa: E402
from cdpc_ros.sim.plant import Plant  # noqa: E402
from cdpc_ros.sim.plant_model import PlantConfig  # noqa: E402
from cdpc_ros.sim.replay import place_sway, replay, replay_through_drives  # noqa: E402


@pytest.fixture(scope='module')
def crane():
    return default_crane()


@pytest.fixture(scope='module')
def cfg():
    return PlantConfig.from_yaml(config_path('crane.yaml'))


def _settled(cfg, ik, mass, offset=0.01):
    """A plant started a centimetre (and 0.05 rad) off the IK pose, settled at its pay-outs."""
    p = Plant(cfg, mass, (ik.p[0] + offset, ik.p[1] - offset, ik.theta + 5 * offset,
                          ik.hoist_length + offset))
    p.set_payouts(ik.unstretched)
    p.settle()
    return p


def _poses(crane, n, seed=7):
    """n (target, mass, platform height, IKSolution) over the frame, seeded; unsolvable skipped."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        target = (rng.uniform(-0.7, 0.7), rng.uniform(0.4, 1.9))
        mass = rng.choice([0.0, rng.uniform(0.0, crane.max_payload), crane.max_payload])
        py = rng.uniform(2.0, 2.8)
        try:
            out.append((target, mass, py, inverse_kinematics(crane, target, mass, py, 'exact')))
        except ValueError:
            continue
    return out


def test_the_settled_plant_is_the_models_equilibrium(crane, cfg):
    """24 poses and masses: platform, theta, payload and tensions as the IK computed them."""
    for target, mass, py, ik in _poses(crane, 24):
        p = _settled(cfg, ik, mass)
        pos, theta = p.pose
        where = f'target {target}, {mass:.2f} kg, P_y {py:.3f}'
        assert abs(theta - ik.theta) < 1e-6, where
        assert np.max(np.abs(pos - ik.p)) < 1e-6, where
        assert np.max(np.abs(p.payload - target)) < 1e-6, where
        assert np.max(np.abs(p.tensions - ik.tensions)) < 0.01, where
        assert abs(p.hoist_length - ik.hoist_length) < 1e-6, where
        assert abs(p.swing) < 1e-6, where


def _period(plant, seconds=12.0, dt=0.0005):
    """Mean period (s) of the swing angle between upward zero crossings of its mean."""
    xs = []
    for _ in range(int(seconds / dt)):
        plant.step(dt)
        xs.append(plant.swing)
    xs = np.array(xs) - np.mean(xs)
    ts = dt * np.arange(1, len(xs) + 1)
    z = np.nonzero((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    crossings = ts[z] - xs[z] * dt / (xs[z + 1] - xs[z])
    return float(np.mean(np.diff(crossings)))


@pytest.mark.parametrize('target, mass', [((0.0, 1.2), 0.0), ((0.45, 0.9), 5.0),
                                          ((-0.5, 1.8), 10.0)])
def test_the_small_swing_period_is_the_linearised_models(crane, target, mass):
    cfg = PlantConfig.from_yaml(config_path('crane.yaml'), structural_damping=0.0,
                                swing_damping=0.0)
    ik = inverse_kinematics(crane, target, mass, 2.4, 'exact')
    p = _settled(cfg, ik, mass, offset=0.0)
    p.data.qpos[p._q['swing']] += 0.002           # a 2 mrad swing
    mujoco.mj_forward(p.model, p.data)
    measured = _period(p)
    expected = swing_period(crane, ik, mass)
    assert measured == pytest.approx(expected, rel=1e-3)
    if mass > 0:       # the rigid-pivot pendulum is measurably short: the compliance matters
        rigid = 2 * math.pi * math.sqrt(ik.hoist_length / 9.81)
        assert abs(measured - rigid) > 2 * abs(measured - expected)


def test_energy_is_conserved_without_damping(crane):
    cfg = PlantConfig.from_yaml(config_path('crane.yaml'), structural_damping=0.0,
                                swing_damping=0.0)
    ik = inverse_kinematics(crane, (0.0, 1.2), 5.0, 2.4, 'exact')
    p = _settled(cfg, ik, 5.0, offset=0.0)
    rest = p.energy()
    p.data.qpos[p._q['swing']] += 0.1             # a 0.1 rad swing: 0.3 J above rest
    p.data.qvel[p._v['px']] = 0.05                # and the platform moving
    mujoco.mj_forward(p.model, p.data)
    e0 = p.energy()
    energies = []
    for _ in range(1000):                         # 10 s
        p.step(0.01)
        energies.append(p.energy())
    energies = np.array(energies)
    assert np.max(np.abs(energies - e0)) < 1e-3 * abs(e0)
    # the stricter figure: within 1 % of the energy the swing and the push put in
    assert np.max(np.abs(energies - e0)) < 1e-2 * (e0 - rest)
    assert abs(p.swing) > 0.05                    # and it still swings


def test_steadying_the_payload_stills_the_swing_and_nothing_else(crane):
    """cdpc_plant/steady_payload: a 0.1 rad swing taken away; the crane then rests (crane.yaml's
    damping: the swing's is zero, it would last for ever)."""
    cfg = PlantConfig.from_yaml(config_path('crane.yaml'))
    assert cfg.swing_damping == 0.0
    ik = inverse_kinematics(crane, (0.2, 1.1), 5.0, 2.4, 'exact')
    p = _settled(cfg, ik, 5.0, offset=0.0)
    still = p.payload.copy()
    p.data.qpos[p._q['swing']] += 0.1
    p.data.qvel[p._v['swing']] = 0.2
    mujoco.mj_forward(p.model, p.data)
    for _ in range(37):                      # swinging, somewhere in its period
        p.step(0.01)
    swing, rate = p.steady_payload()
    assert abs(swing) > 0.01 or abs(rate) > 0.01
    # at rest: plumb below the hoist point H, the model's equilibrium at these pay-outs
    assert p.swing == pytest.approx(0.0, abs=1e-6)
    assert np.max(np.abs(p.data.qvel)) < 1e-6
    h = p.data.site_xpos[p._site['H']]
    assert p.payload[0] == pytest.approx(h[0], abs=1e-6)
    assert p.pose[1] == pytest.approx(ik.theta, abs=1e-5)
    # and stays still: over the next 4 s it moves by under 1 % of the swing it had
    xs = []
    for _ in range(400):
        p.step(0.01)
        xs.append(p.payload[0])
    assert np.ptp(xs) < 1e-5, np.ptp(xs)
    assert np.hypot(*(p.payload - still)) < 1e-6


def test_a_slack_cable_exerts_nothing(crane, cfg):
    ik = inverse_kinematics(crane, (0.2, 1.2), 5.0, 2.4, 'exact')
    p = _settled(cfg, ik, 5.0, offset=0.0)
    accelerations = []
    for slack in (0.02, 0.2):                     # cable 3 paid out 2 and 20 cm beyond taut
        p.set_payouts(ik.unstretched + [0.0, 0.0, ik.lengths[2] - ik.unstretched[2] + slack])
        mujoco.mj_forward(p.model, p.data)
        assert p.tensions[2] == 0.0
        accelerations.append(p.data.qacc.copy())
        # nor does its damper when the crane moves; the taut cables' dampers pull
        p.data.qvel[:] = 0.05
        mujoco.mj_forward(p.model, p.data)
        assert p.data.actuator_force[2] == 0.0 and np.all(p.data.actuator_force[:2] != 0.0)
        p.data.qvel[:] = 0.0
    # the same dynamics however slack, and not those of the taut crane
    assert np.allclose(accelerations[0], accelerations[1], rtol=0, atol=1e-12)
    p.set_payouts(ik.unstretched)
    mujoco.mj_forward(p.model, p.data)
    assert np.max(np.abs(p.data.qacc)) < 1e-3 < np.max(np.abs(accelerations[0]))
    # a taut cable: t = k (L - L0) on its measured length
    assert p.tensions[2] == pytest.approx(cfg.stiffness[2] * (p.data.ten_length[2]
                                          - p.model.tendon_lengthspring[2, 1]), rel=1e-12)


@pytest.mark.parametrize('haul, watched', [
    ((0.004, -0.003, 0.002), True), ((0.0004, -0.0003, 0.0002), False)])
def test_a_ramp_is_the_rest_lengths_set_at_every_timestep(crane, cfg, haul, watched):
    """Plant.ramp against set_payouts + one mj_step per timestep, written out here.

    A fast haul (m per 5 ms cycle) slackens cable 3: its damper is then gated at every step; a
    slow one keeps every cable taut and the dampers as they were for the ramp.
    """
    ik = inverse_kinematics(crane, (0.1, 1.1), 5.0, 2.4, 'exact')
    a, b = _settled(cfg, ik, 5.0), _settled(cfg, ik, 5.0)
    damping = a.model.actuator_gainprm[:, 0].copy()
    haul = np.array(haul)
    gated, gate = [], b._gate
    b._gate = lambda: (gated.append(1), gate())
    start, dt = a.payouts.copy(), a.model.opt.timestep
    for cycle in range(3):
        n = int(round(0.005 / dt))
        begin = start + cycle * haul
        a.data.ctrl[:] = haul / (n * dt)         # the cable dampers follow the pay-out rate
        for i in range(1, n + 1):
            rest = begin + haul * (i / n) + a._offsets
            a.model.tendon_lengthspring[:, 1] = rest
            damper = np.where(a.data.ten_length > rest, damping, 0.0)   # off while slack
            a.model.actuator_gainprm[:, 0], a.model.actuator_biasprm[:, 2] = damper, -damper
            mujoco.mj_step(a.model, a.data)
        b.ramp(begin + haul, n)
    # the same rest lengths up to rounding (summed in another order)
    assert np.allclose(a.data.qpos, b.data.qpos, rtol=0, atol=1e-12)
    assert np.allclose(a.data.qvel, b.data.qvel, rtol=0, atol=1e-9)
    assert np.allclose(b.payouts, start + 3 * haul, rtol=0, atol=1e-15)
    assert b.time == pytest.approx(a.time + 3 * 0.005)     # a.time: settle only, not advanced
    assert np.max(np.abs(b.data.qpos - _settled(cfg, ik, 5.0).data.qpos)) > 1e-4   # it moved
    assert (len(gated) > 3 * n) is watched


def test_the_plants_time_follows_uneven_advances_exactly(crane, cfg):
    """Advances of 0.1 to 1.9 ms on 0.25 ms steps: plant time = their sum, within a step."""
    ik = inverse_kinematics(crane, (0.1, 1.1), 5.0, 2.4, 'exact')
    p = _settled(cfg, ik, 5.0)
    rng = np.random.default_rng(11)
    t0, total, start = p.time, 0.0, p.payouts.copy()
    for k in range(400):
        dt = rng.uniform(0.0001, 0.0019)
        total += dt
        p.advance(start - 0.02 * total, dt)         # hauled in at 2 cm/s
        assert total - cfg.timestep - 1e-12 <= p.time - t0 <= total + 1e-12
    # the rest lengths follow the haul on the plant's own clock
    assert np.allclose(p.payouts, start - 0.02 * total, atol=0.02 * cfg.timestep + 1e-12)


def test_lockstep_advances_one_cycle_per_sync_and_reports_tensions_as_torque(crane, cfg):
    """The simulated crane on a virtual bus, driven by the master as the bridge drives it."""
    from cdpc_ros.canopen_master import cia402 as c
    from cdpc_ros.sim.crane import lockstep_with_master, read_drives_yaml

    configs = read_drives_yaml(config_path('drives.yaml'))
    channel = f'cdpc_sim_lockstep_{time.monotonic_ns()}'
    with lockstep_with_master(cfg, configs, channel) as (sim, master, held):
        time.sleep(0.1)     # the SYNCs enable() sent have stepped the plant
        t0, steps0 = sim.measured()[0], sim.steps
        # 200 SYNCs at uneven wall-clock intervals: 1 s of plant time, the cables hauled in 2 cm
        step = [round(0.02 / r * cfg.counts_per_rad / 200)
                for cfg, r in zip(configs, crane.winch_radius)]
        targets = dict(held)
        for k in range(200):
            targets = {cfg.node_id: targets[cfg.node_id] - s for cfg, s in zip(configs, step)}
            master.heartbeat()
            master.send_cycle({nid: c.CW_ENABLE_OPERATION for nid in targets}, targets)
            time.sleep(0.001 * (k % 3))
        deadline = time.monotonic() + 2.0
        while sim.steps - steps0 < 200 and time.monotonic() < deadline:
            time.sleep(0.01)
        # under the plant's lock: the 200th advance has completed
        assert sim.measured()[0] - t0 == pytest.approx(1.0, abs=1e-9)
        assert all(st.cia402_state == c.OPERATION_ENABLED for st in master.snapshot().values())
        # the pay-outs are the drives' positions through counts, gear and sign
        expected = [cfg.to_rad(targets[cfg.node_id]) * r
                    for cfg, r in zip(configs, crane.winch_radius)]
        assert np.allclose(sim.payouts(), expected, atol=1e-9)
        assert np.allclose(sim.plant.payouts, expected, atol=1e-9)
        # torque actual (per mille of rated torque, at the motor) is the plant's tension: the
        # TPDOs of a SYNC carry the tensions the plant had when the SYNC came (then it steps)
        tensions = sim.plant.tensions.copy()
        master.heartbeat()
        master.send_cycle({nid: c.CW_ENABLE_OPERATION for nid in targets}, targets)
        deadline = time.monotonic() + 2.0
        while sim.steps - steps0 < 201 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05)
        snap = master.snapshot()
        for k, cfg in enumerate(configs):
            permille = cfg.sign * tensions[k] * crane.winch_radius[k] / cfg.gear_ratio \
                / cfg.rated_torque * 1e3
            assert snap[cfg.node_id].torque == pytest.approx(permille, abs=0.5)
        assert min(sim.plant.tensions) > 0


def test_the_drives_torque_actual_never_waits_for_the_plant(cfg):
    """A TPDO's tensions while another thread holds the plant (steady_payload settles for
    seconds): the last ones read, at once; after it, the plant's, k (L - L0) of its tendons.

    A bus thread that waited would stop handling the master's heartbeats, and the drives would
    report a lost master (EMCY 0x8130) after their consumer time.
    """
    import threading

    from cdpc_ros.sim.crane import read_drives_yaml, SimulatedCrane

    sim = SimulatedCrane(cfg, read_drives_yaml(config_path('drives_sim.yaml')),
                         f'cdpc_sim_torque_{time.monotonic_ns()}', 'virtual', payload_mass=5.0)
    try:
        before = list(sim.tensions())
        with sim._lock:
            sim.advance(sim.plant.payouts - 0.002, 0.01)      # hauled in 2 mm: tensions rise
        held, release = threading.Event(), threading.Event()

        def hold():
            with sim._lock:
                held.set()
                release.wait(5.0)
        holder = threading.Thread(target=hold)
        holder.start()
        assert held.wait(2.0)
        during = []
        reader = threading.Thread(target=lambda: during.extend(sim.tensions()))
        reader.start()
        reader.join(3.0)
        returned = not reader.is_alive()       # while the plant is still held
        release.set()
        holder.join()
        reader.join()
        assert returned and during == before
        d, m = sim.plant.data, sim.plant.model
        stretch = d.ten_length - m.tendon_lengthspring[:, 1]
        after = np.array(sim.tensions())
        assert np.all(after > np.array(before) + 1.0)
        # spring minus damper pull, as the plant's physics has them
        assert np.allclose(after, np.array(cfg.stiffness) * stretch - d.actuator_force, atol=1e-9)
    finally:
        sim.close()


def _sensitivity():
    import importlib.util
    import sys

    scripts = os.path.join(ROOT, 'scripts')
    if scripts not in sys.path:
        sys.path.insert(0, scripts)     # its helper, as when it runs as a script
    path = os.path.join(scripts, 'sensitivity_table.py')
    spec = importlib.util.spec_from_file_location('sensitivity_table', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_model_error_table_measures_what_the_model_predicts(crane, cfg):
    """docs/model.md's model-error table: the nominal plant lands on target; a 10 % heavier
    payload lands where the forward model puts it for that mass (both independent of the
    table's code), and the table lists each error the issue asks for."""
    st = _sensitivity()
    assert np.max(st.payload_errors(crane, cfg, 1.0)) < 1e-6
    got = st.payload_errors(crane, cfg, 1.1)
    want = []
    for target, py in st.TARGETS:
        for ml in st.MASSES:
            if ml == 0.0:
                continue
            ik = inverse_kinematics(crane, target, ml, py, 'exact')
            fk = forward_kinematics(crane, ik.motor_angles, 1.1 * ml, guess=(
                ik.p[0], ik.p[1], ik.theta, ik.drum_angle))
            want.append(np.hypot(*(fk.end_effector - np.asarray(target))))
    np.testing.assert_allclose(got, want, atol=2e-6)
    assert np.max(got) > 1e-4                 # a payload mass error does cost something
    labels = [label for label, _, _ in st.errors(cfg)]
    for words in ('payload mass +10', 'platform mass -10', 'centre of mass +5 mm',
                  'hoist drum radius r_h +1 %', 'exit point A3 +5 mm'):
        assert any(words in label for label in labels), words


def _replay(cfg, crane, segment, mass, after):
    """The payload (x, y, m) every 5 ms along a segment and ``after`` s beyond, on a plant."""
    assert segment.payload_mass == mass
    return replay(crane, cfg, tj.Plan([segment]), after=after)[1]


def test_the_cables_damp_vibration_and_not_motion(crane):
    """Kelvin-Voigt cables: a cable mode rings down; a moving platform feels no drag.

    A 1 mm pay-out step on cable 1 rings the platform: 1 s on, cable 1's tension ripple (about
    its slow trend) is below a tenth of the undamped plant's, which keeps its own. A traverse
    with the cables following it swings the payload by a metre, the same with damping and
    without to 0.1 mm: no damper acts on a motion that does not stretch the cables.
    """
    ik = inverse_kinematics(crane, (0.2, 1.2), 5.0, 2.4, 'exact')

    def ripple(w):
        n = np.arange(len(w))
        return np.ptp(w - np.polynomial.polynomial.polyval(
            n, np.polynomial.polynomial.polyfit(n, w, 2)))

    ripples = {}
    for damping in (0.02, 0.0):
        cfg = PlantConfig.from_yaml(config_path('crane.yaml'), structural_damping=damping)
        p = Plant(cfg, 5.0, (ik.p[0], ik.p[1], ik.theta, ik.hoist_length))
        p.set_payouts(ik.unstretched)
        p.settle()
        p.set_payouts(ik.unstretched + [0.001, 0.0, 0.0])
        tension = []
        for _ in range(1100):
            p.step(0.001)
            tension.append(p.tensions[0])
        ripples[damping] = ripple(np.array(tension[:100])), ripple(np.array(tension[1000:]))
    assert ripples[0.0][1] > 0.8 * ripples[0.0][0] > 1.0                    # N: it rings on
    assert ripples[0.02][1] < 0.1 * ripples[0.0][1]
    limits = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))
    a = inverse_kinematics(crane, (-0.4, 0.5), 5.0, 2.4, 'exact')
    b = inverse_kinematics(crane, (0.4, 0.5), 5.0, 2.4, 'exact')
    seg = tj.plan_segment('traverse', np.array([-0.4, 2.4, a.hoist_length]),
                          np.array([0.4, 2.4, b.hoist_length]), 5.0, limits)
    damped, undamped = (_replay(PlantConfig.from_yaml(config_path('crane.yaml'),
                                                      structural_damping=z), crane, seg, 5.0, 2.0)
                        for z in (0.02, 0.0))
    assert np.ptp(undamped[:, 0]) > 0.5
    assert np.max(np.abs(damped - undamped)) < 1e-4


@pytest.mark.parametrize('mass', [0.0, 5.0, 10.0])
def test_scheduled_zv_leaves_no_swing_on_the_plant(crane, cfg, mass):
    """A 0.95 m traverse shaped by the planner's ZV on the period schedule, on the plant.

    The swing's period changes by about 0.5 % along it, which a ZV shaper for one period does
    not follow: it leaves more than 0.5 mm peak-to-peak over 3 s; the scheduled one leaves less
    than half that and below 0.4 mm, both ways. Unshaped, the payload swings by decimetres.
    """
    limits = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))
    planner = Planner(crane, 'exact', limits, 'zv')
    for x0, x1 in ((-0.5, 0.45), (0.45, -0.5)):
        start, _ = planner.task_point((x0, 0.45), mass, 2.4)
        end, _ = planner.task_point((x1, 0.45), mass, 2.4)
        scheduled = run_to_end(planner.segment('traverse', start, end, mass))
        plain = tj.Segment(scheduled.label, start, end, mass,
                           scheduled.reference.duration + scheduled.shaper[-1][0],
                           scheduled.reference, planner.shaper(start, end, mass))
        unshaped = tj.Segment(scheduled.label, start, end, mass, scheduled.reference.duration,
                              scheduled.reference)
        sway = {}
        for name, seg in (('scheduled', scheduled), ('plain', plain), ('none', unshaped)):
            x = _replay(cfg, crane, seg, mass, 3.0)[-int(3.0 / 0.005):, 0]
            sway[name] = np.ptp(x)
            if name != 'none':
                assert abs(np.mean(x) - x1) < 1e-4, (name, x1)      # it arrived
        assert sway['scheduled'] < min(4e-4, 0.5 * sway['plain']), sway
        assert 5e-4 < sway['plain'] < 0.01 < sway['none'], sway


def test_the_demos_pick_and_place_arrives_without_swinging(crane, cfg):
    """The demo's pick-and-place on the plant, without timing or drives, at 0, 5 and 10 kg.

    Shaped (ZV on the period schedule): under 0.3 mm of sway over the place dwell and the
    payload within 0.2 mm of the place point; unshaped it swings by centimetres; the shaped
    cycle is at most 25 % longer.
    """
    start, pick, place = (-0.5, 0.9), (-0.5, 0.6), (0.45, 0.9)
    limits = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))
    for mass in (0.0, 5.0, 10.0):
        got = {}
        for shaping in ('zv', 'none'):
            planner = Planner(crane, 'exact', limits, shaping)
            task, _ = planner.task_point(start, 0.0, 2.4)
            plan = run_to_end(planner.pick_and_place(task, 0.0, pick, place, mass))
            times, payload = replay(crane, cfg, plan)
            got[shaping] = plan.duration, *place_sway(plan, times, payload, place)
            # the window is the last 0.5 s, the wait at place
            assert plan.segments[-1].label == 'wait at place'
        (cycle, sway, error), (bare, swing, _) = got['zv'], got['none']
        assert sway < 3e-4 and error < 2e-4, got
        assert swing > 0.01, got
        assert bare < cycle <= 1.25 * bare


def test_a_replay_refuses_bad_input(crane, cfg):
    plan = tj.Plan([tj.dwell('wait', np.array([0.0, 2.4, 1.2]), 0.0, 0.1)])
    for period, after in ((0.0, 0.0), (math.nan, 0.0), (0.005, -1.0)):
        with pytest.raises(ValueError, match='period must be > 0'):
            replay(crane, cfg, plan, period=period, after=after)
    times, payload = replay(crane, cfg, plan)
    with pytest.raises(ValueError, match='does not cover'):
        place_sway(plan, times + 1.0, payload, (0.0, 1.2))      # all after the plan's end


def test_the_pick_and_place_through_the_drives_arrives_without_swinging(crane, cfg):
    """The same at 5 kg through the CANopen master and the simulated drives, in lockstep.

    Planned from the pose the crane powers on in (forward kinematics of the drives' positions):
    the counts, the drives' CSP following and the TPDOs add nothing the plan did not leave, under
    0.3 mm of sway and 0.2 mm of error at place, as without them.
    """
    from cdpc_ros.sim.crane import read_drives_yaml

    configs = read_drives_yaml(config_path('drives.yaml'))
    limits = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))
    planner = Planner(crane, 'exact', limits, 'zv')
    starts = []

    def planning(start):
        starts.append(start)
        return run_to_end(planner.pick_and_place(start, 0.0, (-0.5, 0.6), (0.45, 0.9), 5.0))

    plan, times, payload = replay_through_drives(crane, cfg, configs, (-0.5, 0.9, 2.4), planning)
    # it started where it powered on: near the home point, the payload at rest there
    assert abs(starts[0][0] + 0.5) < 0.03 and abs(starts[0][1] - 2.4) < 0.05
    assert np.hypot(*(payload[0] - (starts[0][0], 0.9))) < 0.05
    sway, error = place_sway(plan, times, payload, (0.45, 0.9))
    assert sway < 3e-4 and error < 2e-4, (sway, error)
