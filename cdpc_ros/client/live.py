# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""cdpc_live: the crane live in the Foxglove app, from any install (no RViz, no foxglove_bridge).

``ros2 run cdpc_ros cdpc_live [--host 127.0.0.1] [--port 8765]`` (or ``make demo
DEMO_ARGS=--live``) subscribes to the crane's topics as node ``cdpc_live`` and serves them with
the Foxglove SDK's WebSocket server; in the Foxglove app, *Open connection*, Foxglove WebSocket,
``ws://127.0.0.1:8765``, and the layout ``foxglove/cdpc_layout.json``. Channels:

- ``/cdpc/scene`` (foxglove.SceneUpdate, frame ``world``): the frame, the static workspace's
  outline for the payload hoisted, the cables, the platform, the hoist line and the payload as
  commanded, the payload estimated from the measured winch angles and the plant's payload;
- ``/tf`` (foxglove.FrameTransforms): /tf and /tf_static as the crane publishes them
  (cdpc_ros.ros.frames; the static ones again every second, for a late viewer);
- ``/cdpc/tensions``, ``/cdpc/winch_angles``, ``/cdpc/inclination``, ``/cdpc/sway``,
  ``/cdpc/motion_status`` (JSON, schemas in cdpc_ros.client.live_scene.SCHEMAS): plottable.

The Foxglove SDK is an optional extra (``pip install foxglove-sdk``; ``make setup`` installs it);
no node imports it. ``python -m cdpc_ros.client.live --render BAG PNG`` draws the scene at the
end of a recorded bag's first place dwell (docs/viewing.md's picture).
"""

import argparse
import math
import sys
import time

from cdpc_ros.client.live_scene import CraneView, json_schema, render, SCHEMAS

#: What the process says when the SDK is missing.
MISSING_SDK = ('cdpc_live: needs the Foxglove SDK, which is an optional extra: '
               'pip install foxglove-sdk')


def foxglove_scene(fm, entities, stamp):
    """Return the foxglove.messages.SceneUpdate of CraneView.scene's entities."""
    kinds = {'strip': fm.LinePrimitiveLineType.LineStrip,
             'loop': fm.LinePrimitiveLineType.LineLoop,
             'list': fm.LinePrimitiveLineType.LineList}
    ident = fm.Pose(position=fm.Vector3(), orientation=fm.Quaternion(w=1.0))
    out = []
    for e in entities:
        colour = fm.Color(r=e.colour[0], g=e.colour[1], b=e.colour[2], a=e.colour[3])
        lines = [fm.LinePrimitive(type=kinds[kind], pose=ident, thickness=0.02, color=colour,
                                  points=[fm.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                                          for p in pts])
                 for kind, pts in e.lines]
        spheres = [fm.SpherePrimitive(
            pose=fm.Pose(position=fm.Vector3(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                         orientation=fm.Quaternion(w=1.0)),
            size=fm.Vector3(x=d, y=d, z=d), color=colour) for c, d in e.spheres]
        out.append(fm.SceneEntity(timestamp=stamp, frame_id='world', id=e.id, lines=lines,
                                  spheres=spheres))
    return fm.SceneUpdate(entities=out)


def foxglove_transforms(fm, transforms):
    """Return the foxglove.messages.FrameTransforms of geometry_msgs/TransformStamped."""
    out = []
    for t in transforms:
        tr, r = t.transform.translation, t.transform.rotation
        out.append(fm.FrameTransform(
            timestamp=fm.Timestamp(t.header.stamp.sec, t.header.stamp.nanosec),
            parent_frame_id=t.header.frame_id, child_frame_id=t.child_frame_id,
            translation=fm.Vector3(x=tr.x, y=tr.y, z=tr.z),
            rotation=fm.Quaternion(x=r.x, y=r.y, z=r.z, w=r.w)))
    return fm.FrameTransforms(transforms=out)


def feed(view, node):
    """Subscribe ``node`` to the crane's topics, each updating ``view``."""
    from cdpc_interfaces.msg import MotionStatus
    from geometry_msgs.msg import PointStamped, PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from cdpc_ros.ros.conversions import point_to_xy, pose_theta
    from cdpc_ros.ros.qos import CONTROL_QOS, LATCHED_QOS

    def pose(msg):
        return point_to_xy(msg.pose.position), pose_theta(msg.pose)

    def setter(name, convert):
        return lambda msg: setattr(view, name, convert(msg))

    sub = node.create_subscription
    sub(PoseStamped, 'cdpc/platform_pose', setter('pose', pose), CONTROL_QOS)
    sub(PointStamped, 'cdpc/payload_target', setter('payload', lambda m: point_to_xy(m.point)),
        CONTROL_QOS)
    sub(PointStamped, 'cdpc/payload_estimate',
        setter('estimate', lambda m: point_to_xy(m.point)), CONTROL_QOS)
    sub(PoseStamped, 'cdpc/platform_measured', setter('plant_pose', pose), CONTROL_QOS)
    sub(PointStamped, 'cdpc/payload_measured',
        setter('plant_payload', lambda m: point_to_xy(m.point)), CONTROL_QOS)
    sub(JointState, 'cdpc/cable_tensions_measured', setter('tensions', lambda m: list(m.effort)),
        CONTROL_QOS)
    sub(JointState, 'cdpc/winch_states', setter('winch_angles', lambda m: list(m.position)),
        CONTROL_QOS)
    sub(MotionStatus, 'cdpc/motion_status',
        setter('status', lambda m: (m.state, m.detail, m.progress)), LATCHED_QOS)
    sub(Float64, 'cdpc/payload_mass', setter('payload_mass', lambda m: float(m.data)),
        LATCHED_QOS)


def serve(args, crane):
    """Run the node and the server until Ctrl-C; return the exit status."""
    try:
        import foxglove
        from foxglove import channels as fc
        from foxglove import messages as fm
    except ImportError:
        print(MISSING_SDK, file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from tf2_msgs.msg import TFMessage

    from cdpc_ros.ros import frames

    try:
        server = foxglove.start_server(name='cdpc_live', host=args.host, port=args.port)
    except RuntimeError as err:          # the SDK's FoxgloveError: the port taken, a bad host
        print(f'cdpc_live: cannot serve on {args.host}:{args.port}: {err}', file=sys.stderr)
        return 1
    rclpy.init(args=args.ros_args)
    node = rclpy.create_node('cdpc_live')
    view = CraneView(crane)
    feed(view, node)
    scene = fc.SceneUpdateChannel('/cdpc/scene')
    tf = fc.FrameTransformsChannel('/tf')
    plots = {name: foxglove.Channel(f'/cdpc/{name}', schema=json_schema(name))
             for name in SCHEMAS}
    static = {}

    def on_tf(msg, remember=False):
        if remember:
            static.update({t.child_frame_id: t for t in msg.transforms})
        tf.log(foxglove_transforms(fm, msg.transforms))

    node.create_subscription(TFMessage, '/tf', on_tf, frames.TF_QOS)
    node.create_subscription(TFMessage, '/tf_static', lambda m: on_tf(m, True),
                             frames.TF_STATIC_QOS)
    last_static = [0.0]

    def tick():
        now = time.time()
        stamp = fm.Timestamp(int(now), int((now % 1.0) * 1e9))
        scene.log(foxglove_scene(fm, view.scene(), stamp))
        for name, value in view.values().items():
            plots[name].log(value)
        if static and now - last_static[0] >= 1.0:
            last_static[0] = now
            tf.log(foxglove_transforms(fm, static.values()))

    node.create_timer(1.0 / args.rate, tick)
    print(f'cdpc_live: serving ws://{args.host}:{server.port} (Foxglove: Open connection, '
          'Foxglove WebSocket; layout foxglove/cdpc_layout.json)', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        server.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def render_bag(bag, png, crane):
    """Draw the scene at the end of a bag's first place dwell (or at its end)."""
    from cdpc_ros.client.plots import read_bag
    from cdpc_ros.planning.motion import PICK_AND_PLACE_PHASES
    from cdpc_ros.ros.conversions import point_to_xy, pose_theta

    dwell = PICK_AND_PLACE_PHASES[-1]
    data = read_bag(bag)
    view = CraneView(crane)
    status = data.get('/cdpc/motion_status', [])
    until = status[-1][0] if status else math.inf
    for k, (t, m) in enumerate(status):      # the end of the first pick-and-place's place dwell
        if m.detail == dwell and (k + 1 == len(status)
                                  or status[k + 1][1].detail != dwell):
            until = t
            break

    def last(topic):
        msgs = [m for t, m in data.get(topic, []) if t <= until]
        return msgs[-1] if msgs else None

    pose, plant = last('/cdpc/platform_pose'), last('/cdpc/platform_measured')
    if pose is None:
        raise ValueError(f'{bag} holds no /cdpc/platform_pose')
    view.pose = point_to_xy(pose.pose.position), pose_theta(pose.pose)
    for name, topic in (('payload', '/cdpc/payload_target'),
                        ('estimate', '/cdpc/payload_estimate'),
                        ('plant_payload', '/cdpc/payload_measured')):
        msg = last(topic)
        if msg is not None:
            setattr(view, name, point_to_xy(msg.point))
    if plant is not None:
        view.plant_pose = point_to_xy(plant.pose.position), pose_theta(plant.pose)
    mass = last('/cdpc/payload_mass')
    view.payload_mass = mass.data if mass is not None else 0.0
    return render(view, png, f'the live scene at the end of the place dwell '
                  f'({view.payload_mass:g} kg)')


def main(argv=None):
    """Serve the live view (``cdpc_live``), or ``--render BAG PNG`` a bag's scene."""
    argv = sys.argv[1:] if argv is None else list(argv)
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--host', default='127.0.0.1', help='address to listen on')
    p.add_argument('--port', type=int, default=8765, help='port (0: any free one)')
    p.add_argument('--rate', type=float, default=20.0, help='scene and plots per second')
    p.add_argument('--config', help='crane parameter file (default: the shipped crane.yaml)')
    p.add_argument('--render', nargs=2, metavar=('BAG', 'PNG'),
                   help="draw the scene at a bag's place and exit")
    args = p.parse_args(own)
    args.ros_args = ['cdpc_live', *argv[len(own):]]
    from cdpc_ros.model import load_yaml
    from cdpc_ros.paths import default_crane

    try:
        crane = load_yaml(args.config) if args.config else default_crane()
    except (OSError, ValueError) as err:
        print(f'cdpc_live: cannot start: {err}', file=sys.stderr)
        return 1
    if not args.rate > 0:
        print(f'cdpc_live: cannot start: --rate must be positive, not {args.rate}',
              file=sys.stderr)
        return 1
    if args.render:
        try:
            print(render_bag(args.render[0], args.render[1], crane))
        except (OSError, ValueError) as err:
            print(f'cdpc_live: {err}', file=sys.stderr)
            return 1
        return 0
    return serve(args, crane)


if __name__ == '__main__':
    sys.exit(main())
