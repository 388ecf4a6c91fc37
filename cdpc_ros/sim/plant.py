# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The crane as a MuJoCo plant: the simulated hardware's physics, independent of cdpc_ros.model.

Built from the same crane.yaml (read here, not through cdpc_ros.model) and the paper's geometry:
a planar platform (slides x and y, rotation theta), the payload on the hoist cable below the hoist
point H (eq. 71: H = c + [r_h, -(r_g1 + r_g2)] in the platform frame) as a pendulum (swing angle)
whose length h_l is a slide along the cable. MuJoCo works in x (right), y (out of the plane), z
(up): the crane's y is MuJoCo's z, and a counter-clockwise theta is a rotation about -y.

Cables are spatial tendons with a spring of stiffness k_i and a dead band [0, L0_i]: the tension
is k_i max(0, L_i - L0_i) and a slack cable pushes nothing. L0_i comes from the winch: the drive's
position through its counts, gear and sign, times the winch drum radius. The loop drum's angle is
eliminated with the hoist: phi = N (h0 - h_l) / r_h, so the loop strands' r_p phi terms
(L1 = l1 + r_p phi, L2 = l2 - r_p phi) are pulley branches along the hoist cable with divisor
r_h / (N r_p): cable 2 from H to the payload (h_l), cable 1 from the payload to a site S a fixed
depth D below H (D - h_l). Their tensions then pull the payload up by (t2 - t1) N r_p / r_h,
the drum balance r_p (t2 - t1) = m_l g r_h / N, without a drum coordinate. The drum train's
inertia J (at the loop drum) is the hoist slide's armature J (N / r_h)^2.

Damping is the cables' own (Kelvin-Voigt): a velocity actuator on each tendon pulls
b_i (dL_i/dt - dL0_i/dt), its control the winch's pay-out rate, switched off while the cable is
slack (MuJoCo's tendon damping would act on a slack cable too). A platform that moves with its
cables is not dragged, as joint damping on x, y and theta would drag it; only the swing joint
has damping of its own (``swing_damping``, zero by default).
"""

import math

import numpy as np

from cdpc_ros.sim.plant_model import mjcf

#: Stretch (m) within which a cable is watched at every timestep for turning slack or taut.
SLACK_MARGIN = 1e-4


class Plant:
    """The crane's physics: winch pay-outs in, the platform, payload and cable tensions out.

    Parameters
    ----------
    cfg : PlantConfig
    payload_mass : float
        Payload on the hook (kg); :meth:`set_payload_mass` changes it (a gripper).
    pose : (float, float, float, float)
        Initial platform x, y (m), theta (rad) and hoist length (m): a start near the
        equilibrium of the first pay-outs (:meth:`settle` finds it).
    """

    def __init__(self, cfg, payload_mass=0.0, pose=(0.0, 2.4, 0.0, 1.0)):
        import mujoco

        self.mujoco = mujoco
        self.cfg = cfg
        self.model = mujoco.MjModel.from_xml_string(mjcf(cfg, payload_mass))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._q = {name: m.joint(name).qposadr[0] for name in
                   ('px', 'py', 'theta', 'swing', 'hoist')}
        self._v = {name: m.joint(name).dofadr[0] for name in self._q}
        self._payload = m.body('payload').id
        self._site = {name: m.site(name).id for name in ('E', 'H')}
        self._offsets = np.array(cfg.tendon_offsets())
        self._k = np.array(cfg.stiffness)
        # views into the model's and data's arrays (MuJoCo's attributes build a new view at every
        # access, a microsecond each: the real-time plant reads them thousands of times a second)
        self._springs = m.tendon_lengthspring[:, 1]
        self._gain, self._bias = m.actuator_gainprm[:, 0], m.actuator_biasprm[:, 2]
        self._length, self._rate = self.data.ten_length, self.data.ten_velocity
        self._ctrl, self._pull = self.data.ctrl, self.data.actuator_force
        self.payouts = np.zeros(3)
        self.time = 0.0
        self._owed = 0.0        # time advanced but not yet stepped (s, less than a timestep)
        px, py, th, hl = pose
        for name, value in (('px', px), ('py', py), ('theta', th), ('hoist', hl)):
            self.data.qpos[self._q[name]] = value
        self.set_damping()

    # -- inputs ---------------------------------------------------------------------------------
    def set_payouts(self, payouts):
        """Unstretched effective cable lengths paid out by the winches (m): the springs' L0."""
        self.payouts = np.asarray(payouts, dtype=float)
        self._springs[:] = self.payouts + self._offsets
        self._pay_out_at(np.zeros(3))

    def _pay_out_at(self, rates):
        """Set the cable dampers for pay-out ``rates`` (m/s): taut cables damped, slack ones not.

        A cable's damper pulls b_i (dL_i/dt - dL0_i/dt), the rate of its stretch, only while the
        cable is taut (L_i > L0_i at the last step); a slack cable's damper is off, as its spring
        is.
        """
        self._ctrl[:] = rates
        self._gate()

    def _gate(self):
        """Turn each cable's damper on if it is taut at the last step, off if it is slack."""
        b = np.where(self._length > self._springs, self._b, 0.0)
        self._gain[:] = b
        np.negative(b, out=self._bias)

    def _may_go_slack(self, seconds):
        """Tell whether a damped cable could turn slack or taut within ``seconds`` (s).

        Its stretch is within twice what its stretch rate covers in that time, plus
        SLACK_MARGIN: then the dampers are gated at every timestep, not once for the ramp.
        """
        if not self._b.any():
            return False
        stretch = np.abs(self._length - self._springs)
        reach = np.abs(self._rate - self._ctrl)
        reach *= 2.0 * seconds
        reach += SLACK_MARGIN
        return bool((stretch <= reach).any())

    def set_payload_mass(self, mass):
        """Set the payload on the hook (kg): a gripper taking it up or letting it go."""
        self.model.body_mass[self._payload] = max(float(mass), self.cfg.min_payload_mass)
        self.set_damping()

    def set_damping(self):
        """Damp the cables (Kelvin-Voigt) and the swing from the damping ratios.

        Each cable pulls b_i times its stretch rate besides its spring, b_i = 2 zeta k_i / w,
        with w = sqrt(sum k / M_x) the platform's translation mode (M_x the present joint-space
        inertia of x, platform and payload): the platform's and hoist's vibrations decay, and a
        platform moving with its cables feels no drag. The swing, which no cable's stretch
        follows, is damped at its joint: c = 2 zeta w M, w = sqrt(g / h_l).
        """
        mj, m, d, cfg = self.mujoco, self.model, self.data, self.cfg
        mj.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, full)
        px, swing = self._v['px'], self._v['swing']
        w_x = math.sqrt(sum(cfg.stiffness) / full[px, px])
        w_swing = math.sqrt(9.81 / max(self.hoist_length, 0.05))
        m.dof_damping[:] = 0.0
        m.dof_damping[swing] = 2.0 * cfg.swing_damping * w_swing * full[swing, swing]
        self._b = 2.0 * cfg.structural_damping * np.array(cfg.stiffness) / w_x
        self._gate()

    def steady_payload(self, seconds=10.0):
        """Still the payload, as a hand on the rope and a wait would: the crane comes to rest.

        The rope is put plumb and not turning in the base frame (the swing angle, relative to the
        platform, becomes -theta and its rate -theta_dot), then :meth:`settle` brings every
        degree of freedom to rest at the present pay-outs (within ``seconds`` of plant time).
        Returns the swing angle (rad) and rate (rad/s) taken away.
        """
        q, v = self.data.qpos, self.data.qvel
        was = (self.swing, float(v[self._v['swing']] + v[self._v['theta']]))
        q[self._q['swing']] = -q[self._q['theta']]
        v[self._v['swing']] = -v[self._v['theta']]
        self.mujoco.mj_forward(self.model, self.data)
        self.settle(seconds)
        return was

    # -- time -----------------------------------------------------------------------------------
    def advance(self, payouts, duration):
        """Advance by ``duration`` (s), the pay-outs (m) ramped to ``payouts``; True if it stepped.

        The plant's time follows the advances exactly: the part of a timestep an advance leaves
        over is carried to the next (1.15 ms of 0.25 ms steps is not rounded to 1.25 or 1.0 ms,
        which would play the winches' motion faster or slower than they made it). An advance
        shorter than what is left of a timestep only adds to the carry.
        """
        timestep = self.model.opt.timestep
        self._owed += float(duration)
        n = int(self._owed / timestep + 1e-6)
        if n < 1:
            return False
        self._owed -= n * timestep
        self.ramp(payouts, n)
        return True

    def ramp(self, payouts, steps):
        """Advance ``steps`` timesteps (>= 1), the pay-outs (m) moving linearly to ``payouts``.

        One timestep of the model at a time, the springs' rest lengths set before each: the
        same as :meth:`set_payouts` then :meth:`step` of one timestep, ``steps`` times, with the
        ramp computed in one go.
        """
        m, d = self.model, self.data
        n = int(steps)
        if n < 1:
            raise ValueError(f'a ramp takes at least one timestep, got {steps!r}')
        target = np.asarray(payouts, dtype=float)
        haul = target - self.payouts
        rests = (self.payouts + self._offsets) + np.arange(1, n + 1)[:, None] / n * haul
        seconds = n * m.opt.timestep
        self._pay_out_at(haul / seconds)
        springs, step = self._springs, self.mujoco.mj_step
        if self._may_go_slack(seconds):
            for rest in rests:
                springs[:] = rest
                self._gate()
                step(m, d)
        else:
            for rest in rests:
                springs[:] = rest
                step(m, d)
        self.payouts = target.copy()
        self.time += seconds
        self._ctrl[:] = 0.0     # at rest at these pay-outs (the dampers are gated at the next)

    def step(self, duration):
        """Advance by duration (s) in timesteps of the model."""
        n = max(1, int(round(duration / self.model.opt.timestep)))
        self._pay_out_at(np.zeros(3))
        if self._may_go_slack(n * self.model.opt.timestep):
            for _ in range(n):
                self._gate()
                self.mujoco.mj_step(self.model, self.data)
        else:
            self.mujoco.mj_step(self.model, self.data, nstep=n)
        self.time += n * self.model.opt.timestep

    def settle(self, seconds=30.0, tolerance=1e-9):
        """Come to rest at the present pay-outs by dynamic relaxation; returns the plant time.

        Each degree of freedom's velocity is zeroed at every peak of its own kinetic energy
        (so that a slow swing and a fast cable mode both lose energy), until the accelerations
        at rest are all below ``tolerance`` (m/s^2, rad/s^2) or after ``seconds`` of plant time.
        """
        mj, m, d = self.mujoco, self.model, self.data
        saved = m.dof_damping.copy(), self._b
        m.dof_damping[:] = 0.0
        self._b = np.zeros(3)
        self._pay_out_at(np.zeros(3))
        full = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, full)
        mass = np.diag(full).copy()
        dt = m.opt.timestep
        last = np.zeros(m.nv)
        spent = 0.0
        while spent < seconds:
            for _ in range(200):
                mj.mj_step(m, d)
                ke = mass * d.qvel * d.qvel
                past = ke < last
                d.qvel[past] = 0.0
                ke[past] = 0.0
                last = ke
            spent += 200 * dt
            moving = d.qvel.copy()
            d.qvel[:] = 0.0
            mj.mj_forward(m, d)
            if np.max(np.abs(d.qacc)) < tolerance:
                break
            d.qvel[:] = moving
        d.qvel[:] = 0.0
        m.dof_damping[:], self._b = saved
        self._pay_out_at(np.zeros(3))
        mj.mj_forward(m, d)
        self.time += spent
        return spent

    # -- outputs --------------------------------------------------------------------------------
    @property
    def pose(self):
        """Platform reference point P (x, y, m) and theta (rad)."""
        q = self.data.qpos
        return np.array([q[self._q['px']], q[self._q['py']]]), float(q[self._q['theta']])

    @property
    def hoist_length(self):
        """h_l (m)."""
        return float(self.data.qpos[self._q['hoist']])

    @property
    def swing(self):
        """Swing angle of the hoist cable from the vertical (rad, counter-clockwise)."""
        return float(self.data.qpos[self._q['swing']] + self.data.qpos[self._q['theta']])

    @property
    def payload(self):
        """The payload point E in the base frame (x, y, m)."""
        p = self.data.site_xpos[self._site['E']]
        return np.array([p[0], p[2]])

    @property
    def tensions(self):
        """Pull of each cable (N): its spring k_i (L_i - L0_i) and damper while taut, >= 0."""
        stretch = self._length - self._springs
        pull = self._k * stretch - self._pull
        return np.where(stretch > 0.0, np.maximum(pull, 0.0), 0.0)

    def energy(self):
        """Return the kinetic plus potential total (J), with the cable springs."""
        self.mujoco.mj_energyPos(self.model, self.data)
        self.mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])


__all__ = ['Plant', 'SLACK_MARGIN']
