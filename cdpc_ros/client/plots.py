# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Plots: the static workspace (``cdpc_workspace``) and a recorded run (``cdpc_plot <bag>``)."""

import argparse
import os
import sys

import numpy as np

from cdpc_ros.ros.conversions import joint_positions, pose_theta, WINCH_NAMES
from cdpc_ros.model import load_yaml
from cdpc_ros.paths import default_crane
from cdpc_ros.model import workspace as ws
from cdpc_ros.model.forward import forward_kinematics


def _pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def read_bag(path, topics=None):
    """Read a rosbag2 bag: {topic: [(time s, message)]}, deserialized by rclpy, in bag order.

    The time is the message's header stamp where it has one (the time its data refers to: a
    measurement's, a command's), else the time the recorder received it: a subscriber that is
    served late (a loaded machine) delays the receive times of a whole topic, not the stamps.
    """
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from cdpc_ros.client.recorder import message_class

    out = {}
    with Reader(path) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:              # (an empty selection would read every connection)
            return out
        classes = {c.id: message_class(c.msgtype) for c in conns}
        for conn, t, data in reader.messages(connections=conns):
            msg = deserialize_message(data, classes[conn.id])
            header = getattr(msg, 'header', None)
            if header is not None and (header.stamp.sec or header.stamp.nanosec):
                t = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
            out.setdefault(conn.topic, []).append((t * 1e-9, msg))
    return out


def plot_workspace(crane, masses, path, resolution=0.02, max_payload_height=1.0):
    """Fig. 4 of the paper for this crane: workspace, eq. 45 boundaries and h_c per mass."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(masses), figsize=(4.2 * len(masses), 4.6), sharey=True)
    lo, hi = crane.frame_x
    top = float(np.max(crane.a[:, 1]))
    x = np.arange(lo, hi + 1e-9, resolution)
    y = np.arange(0.0, top, resolution)
    for ax, m in zip(np.atleast_1d(axes), masses):
        feasible, _, _ = ws.workspace_grid(crane, m - crane.mass, x, y)
        ax.contourf(x, y, feasible.astype(float), levels=[0.5, 1.5], colors=['#9ecae1'])
        bx, y12, y3 = ws.boundary_curves(crane, m)
        ax.plot(bx, y12, 'C1', label='$y_{12}$ (eq. 45)')
        ax.plot(bx, y3, 'C3', label='$y_3$ (eq. 45)')
        title = f'm = {m:g} kg'
        try:
            h = ws.required_height(crane, m, max_payload_height)
            ax.axhline(top - h.ceiling_distance, color='k', ls='--', lw=0.8,
                       label=f'$h_c$ = {h.ceiling_distance:.3f} m')
        except ValueError:
            title += ' (too heavy for the frame)'
        ax.plot(crane.a[:, 0], crane.a[:, 1], 'ks', ms=4)
        ax.set_title(title)
        ax.set_xlabel('platform x (m)')
        ax.legend(loc='lower center', fontsize=8)
    np.atleast_1d(axes)[0].set_ylabel('platform y (m)')
    fig.suptitle('Static workspace of the full model (shaded) and of the two-cable model')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_run(bag, path, crane=None, payload_mass_topic='/cdpc/payload_mass'):
    """Plot a recorded run: payload path, inclination, tensions, motor commands (one PNG)."""
    plt = _pyplot()
    crane = crane or default_crane()
    data = read_bag(bag)
    cmd = data.get('/cdpc/motor_commands_planned', [])
    states = data.get('/cdpc/winch_states', [])
    if not cmd or not states:
        raise ValueError(f'{bag} holds no /cdpc/motor_commands_planned or /cdpc/winch_states')
    masses = data.get(payload_mass_topic, [])
    mass_t = np.array([t for t, _ in masses]) if masses else np.array([0.0])
    mass_v = np.array([m.data for _, m in masses]) if masses else np.array([0.0])

    def mass_at(t):
        k = np.searchsorted(mass_t, t, side='right') - 1
        return float(mass_v[max(k, 0)])

    t0 = min(cmd[0][0], states[0][0])
    fk_t, fk_e, fk_th, fk_ten = [], [], [], []
    guess = None
    for t, m in states[::4]:
        try:
            fk = forward_kinematics(crane, joint_positions(m, WINCH_NAMES), mass_at(t), guess)
        except ValueError:
            guess = None
            continue
        guess = [*fk.p, fk.theta, fk.drum_angle]
        fk_t.append(t - t0)
        fk_e.append(fk.end_effector)
        fk_th.append(fk.theta)
        fk_ten.append(fk.tensions)
    fk_e, fk_ten = np.array(fk_e), np.array(fk_ten)
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    target = data.get('/cdpc/payload_target', [])
    if target:
        tp = np.array([[m.point.x, m.point.y] for _, m in target])
        ax[0, 0].plot(tp[:, 0], tp[:, 1], 'k--', lw=1, label='target (planned)')
    est = data.get('/cdpc/payload_estimate', [])
    if est:
        ep = np.array([[m.point.x, m.point.y] for _, m in est])
        ax[0, 0].plot(ep[:, 0], ep[:, 1], 'C0', lw=1.5, label='estimated (measured winches)')
    ax[0, 0].plot(fk_e[:, 0], fk_e[:, 1], 'C1:', lw=1, label='forward model of winch states')
    ax[0, 0].set(xlabel='x (m)', ylabel='y (m)', title='payload path', aspect='equal')
    ax[0, 0].legend(fontsize=8)
    poses = data.get('/cdpc/platform_pose', [])
    if poses:
        ax[0, 1].plot([t - t0 for t, _ in poses],
                      [np.degrees(pose_theta(m.pose)) for _, m in poses], 'C0',
                      label='commanded (predicted)')
    ax[0, 1].plot(fk_t, np.degrees(fk_th), 'C1:', label='forward model of winch states')
    ax[0, 1].set(xlabel='t (s)', ylabel='theta (deg)', title='platform inclination')
    ax[0, 1].legend(fontsize=8)
    for i in range(3):
        ax[1, 0].plot(fk_t, fk_ten[:, i], label=f't{i + 1}')
    ax[1, 0].axhline(crane.t_min, color='k', ls='--', lw=0.8)
    ax[1, 0].axhline(crane.t_max, color='k', ls='--', lw=0.8, label='t_min, t_max')
    ax[1, 0].set(xlabel='t (s)', ylabel='N', title='cable tensions (forward model)')
    ax[1, 0].legend(fontsize=8)
    q = np.array([joint_positions(m, WINCH_NAMES) for _, m in cmd])
    tc = np.array([t for t, _ in cmd]) - t0
    for i in range(3):
        ax[1, 1].plot(tc, q[:, i], label=f'winch {i + 1}')
    ax[1, 1].set(xlabel='t (s)', ylabel='rad', title='motor commands')
    ax[1, 1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def workspace_main(argv=None):
    """``cdpc_workspace [--config crane.yaml] [--out workspace.png] [--masses 5 13 25]``."""
    p = argparse.ArgumentParser(description='Plot the static workspace of the crane (Fig. 4).')
    p.add_argument('--config', help='crane parameter file (default: the shipped crane.yaml)')
    p.add_argument('--out', default='cdpc_workspace.png')
    p.add_argument('--masses', type=float, nargs='+', default=None,
                   help='platform + payload masses (kg)')
    p.add_argument('--resolution', type=float, default=0.02)
    args = p.parse_args(argv)
    crane = load_yaml(args.config) if args.config else default_crane()
    masses = args.masses or [crane.mass, crane.mass + crane.max_payload / 2,
                             crane.mass + crane.max_payload]
    print(plot_workspace(crane, masses, args.out, args.resolution))


def plot_main(argv=None):
    """``cdpc_plot <bag> [--out run.png] [--config crane.yaml]``."""
    p = argparse.ArgumentParser(description='Plot a recorded cdpc run from its bag.')
    p.add_argument('bag')
    p.add_argument('--out', default=None)
    p.add_argument('--config')
    args = p.parse_args(argv)
    crane = load_yaml(args.config) if args.config else default_crane()
    out = args.out or os.path.join(args.bag, 'run.png')
    try:
        print(plot_run(args.bag, out, crane))
    except (ValueError, OSError) as err:
        print(f'cdpc_plot: {err}', file=sys.stderr)
        sys.exit(1)
