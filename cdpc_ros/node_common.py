# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What every cdpc node shares: crane parameters, diagnostics, and the Jazzy main() pattern."""

import gc
import math
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.exceptions import InvalidHandle
from rclpy.subscription import Subscription
try:
    from rclpy.experimental import EventsExecutor
except ImportError:          # rclpy < 7.1.4: Jazzy installations from before April 2025
    EventsExecutor = None
from std_msgs.msg import Bool

from .model.params import CraneParams, load_yaml, PARAMETERS
from .paths import config_path
from .qos import DIAGNOSTICS_QOS, ESTOP_LISTEN_QOS

#: Longest time run() waits before it checks again whether its context was shut down (s).
SHUTDOWN_POLL_S = 0.25

_POSITIVE = {'geometry.loop_drum_radius', 'geometry.hoist_drum_radius', 'geometry.gear_ratio',
             'platform.mass', 'winches.drum_radius', 'winches.max_velocity',
             'winches.max_acceleration'}


def descriptor(description, read_only=False, low=None, high=None, integer=False, values=None):
    """Build a ParameterDescriptor with an optional range (and the allowed values in the text)."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if values:
        d.additional_constraints = 'one of: ' + ', '.join(values)
    if low is not None or high is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(-1e300 if low is None else low),
                to_value=float(1e300 if high is None else high), step=0.0)]
    return d


def declare_crane_parameters(node):
    """Declare every crane parameter (read-only, described) and build the crane from them.

    Defaults are the shipped config/crane.yaml; a ``--params-file`` overrides them.

    Raises
    ------
    ValueError
        If the parameters do not describe a physical crane (the message names the parameter).
    """
    defaults = load_yaml(config_path()).to_parameters()
    values = {}
    for name, (length, doc) in PARAMETERS.items():
        value = defaults[name]
        if length is None:
            d = descriptor(doc, read_only=True, low=0.0 if name in _POSITIVE else None)
            d.type = ParameterType.PARAMETER_DOUBLE
            value = float(value)
        else:
            d = descriptor(f'{doc}; {length} values', read_only=True)
            d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
            value = [float(v) for v in value]
        values[name] = node.declare_parameter(name, value, d).value
    return CraneParams.from_parameters(values)


class Diagnostics:
    """Publish DiagnosticArray on /diagnostics, as diagnostic_updater does (not on PyPI)."""

    LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
              'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}

    def __init__(self, node, hardware_id='cdpc'):
        self._node = node
        self._hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)

    def publish(self, statuses):
        """Publish (name, level, message, {key: value}) tuples as one DiagnosticArray."""
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        for name, level, message, values in statuses:
            arr.status.append(DiagnosticStatus(
                level=self.LEVELS[level], name=f'{self._node.get_name()}: {name}',
                message=message, hardware_id=self._hardware_id,
                values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
        self._pub.publish(arr)


REALTIME_PRIORITY_DOC = (
    'SCHED_FIFO priority (1-99) of the control thread (the node\'s other threads one below, so '
    'that none holds the GIL while preempted), 0 for normal scheduling; needs CAP_SYS_NICE or '
    'an rtprio limit (/etc/security/limits.conf), else a warning')


def warn_if_not_realtime(node, loop):
    """Log once that a loop asked for SCHED_FIFO and did not get it."""
    if loop.realtime is False:
        node.get_logger().warn(
            f'could not set SCHED_FIFO priority {loop.priority} for the {loop.name} thread '
            '(grant rtprio in /etc/security/limits.conf, or set realtime_priority: 0): it runs '
            'at normal priority')
    if loop.memory_locked is False:
        node.get_logger().warn(
            'could not lock the process memory (mlockall): a page the kernel evicts stalls the '
            f'{loop.name} thread when it is next touched (grant memlock in '
            '/etc/security/limits.conf)')


def is_finite(*values):
    """Whether every value is a finite float."""
    try:
        return all(math.isfinite(float(v)) for v in values)
    except (TypeError, ValueError):
        return False


def report_loop_error(node, loop, what, err):
    """Log a failed cycle of a PeriodicLoop; stop the loop quietly once rclpy is shutting down."""
    if not rclpy.ok():   # SIGINT / SIGTERM: the node's close_on_exit does the rest
        loop.stop()
        return
    node.get_logger().error(f'{what} failed: {type(err).__name__}: {err}',
                            throttle_duration_sec=1.0)


#: Executors a node can choose with its read-only ``executor`` parameter
#: (:func:`declare_executor_parameter`): rclpy's SingleThreadedExecutor, or rclpy's
#: EventsExecutor (rclpy.experimental, in Jazzy since rclpy 7.1.4), which dispatches from C++
#: instead of rebuilding a wait set of every entity in Python at each wake.
EXECUTORS = {'single': 'SingleThreadedExecutor', 'events': 'EventsExecutor'}


def declare_executor_parameter(node, default):
    """Declare the read-only ``executor`` parameter that :func:`run` spins the node with.

    Returns its value (a key of :data:`EXECUTORS` unless the user gave another).
    """
    return node.declare_parameter('executor', default, descriptor(
        "executor that spins this node: 'single' (rclpy's SingleThreadedExecutor) or 'events' "
        '(rclpy.experimental.EventsExecutor: less Python per wake)', read_only=True,
        values=tuple(EXECUTORS))).value


def make_executor(node, threads=1):
    """Return the executor for a node: its ``executor`` parameter, or threads > 1.

    A node that declares the parameter logs which executor spins it. 'events' on an rclpy
    without the EventsExecutor (before 7.1.4) falls back on the SingleThreadedExecutor with a
    warning.

    Raises
    ------
    ValueError
        If the parameter names no executor of :data:`EXECUTORS`.
    """
    context = node.context
    if threads > 1:
        return MultiThreadedExecutor(threads, context=context)
    if not node.has_parameter('executor'):
        return SingleThreadedExecutor(context=context)
    kind = node.get_parameter('executor').value
    if kind not in EXECUTORS:
        raise ValueError(f'executor must be one of {tuple(EXECUTORS)}, got {kind!r}')
    if kind == 'events' and EventsExecutor is None:
        node.get_logger().warning('this rclpy has no rclpy.experimental.EventsExecutor (before '
                                  '7.1.4): the SingleThreadedExecutor spins this node instead')
        kind = 'single'
    executor = EventsExecutor(context=context) if kind == 'events' else \
        SingleThreadedExecutor(context=context)
    node.get_logger().info(f"spun by rclpy's {EXECUTORS[kind]}")
    return executor


class SideSubscription:
    """One topic of a node, received in a thread of its own that waits on it alone.

    Every wake of an rclpy executor walks all of its nodes' entities (parameter and lifecycle
    services, actions, timers, QoS event handlers) in Python and runs the callback as a task:
    measured on two loaded cores, 1.2 ms per message for a small node's SingleThreadedExecutor
    and several for a node with actions, at the rate of the topic. Here a hidden helper node
    (``name``: no parameter services, no rosout; a leading ``_`` hides it from ``ros2 node
    list``) holds the subscription, and the thread waits on one wait set (the subscription and a
    guard condition that wakes it to stop), made once, as rclpy's ``wait_for_message`` waits;
    every message waiting is taken at a wake. The callback gets the message, and the message
    info if it takes two arguments, as an executor would hand them. The topic is resolved by
    ``node``, so its namespace and remaps apply. The subscription's QoS events are not served
    (rclpy's incompatible-QoS warning is not logged for it). An exception of the callback is
    logged (throttled) and the thread goes on.
    """

    #: Longest wait (s) before the thread looks whether its context is still up.
    POLL_S = 0.25
    _ERRORS = (InvalidHandle, _rclpy.RCLError)

    def __init__(self, node, msg_type, topic, callback, qos, name, thread_name):
        self.topic = node.resolve_topic_name(topic)
        self.node = rclpy.create_node(
            name, namespace=node.get_namespace(), context=node.context,
            use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self.subscription = self.node.create_subscription(msg_type, self.topic, callback, qos)
        self._wake = self.node.create_guard_condition(lambda: None)
        self._logger = node.get_logger()
        self._running = True
        self.thread = threading.Thread(target=self._spin, name=thread_name, daemon=True)
        self.thread.start()

    def _spin(self):
        sub, wake, context = self.subscription, self._wake, self.node.context
        with_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo
        timeout = int(self.POLL_S * 1e9)
        with context.handle:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, context.handle)
        while self._running and context.ok():
            try:
                with sub.handle, wake.handle, context.handle:
                    wait_set.clear_entities()
                    wait_set.add_subscription(sub.handle)
                    wait_set.add_guard_condition(wake.handle)
                    wait_set.wait(timeout)
                    while self._running:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                        if taken is None:
                            break
                        try:
                            if with_info:
                                sub.callback(*taken)
                            else:
                                sub.callback(taken[0])
                        except Exception as err:  # noqa: B902 - a bad message must not end it
                            self._logger.error(f'{self.topic} handling failed: '
                                               f'{type(err).__name__}: {err}',
                                               throttle_duration_sec=1.0)
            except self._ERRORS:
                return          # the subscription or the context is going

    def destroy(self):
        """Stop the thread and destroy the helper node (once; again does nothing)."""
        if self.node is None:
            return
        self._running = False
        try:
            self._wake.trigger()
        except self._ERRORS:
            pass
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.node = None


def guard_lifecycle(node):
    """Make a LifecycleNode's change_state refuse, not crash on, a transition it cannot take.

    rclpy 7.1.6 raises out of its change_state service when the transition is not valid in the
    present state (``RCLError: ... Transition is not registered``), which ends the process
    (rclpy#1209, fixed upstream by rclpy PR #1319, not in this release). This wraps the service's
    callback: a transition that is not among the present state's available transitions (by id,
    or by label when one is given) answers ``success: false`` and logs one line, changing
    nothing; any other error of the transition also answers ``success: false``.
    """
    service = node._service_change_state
    original = service.callback
    machine = node._state_machine

    def change_state(request, response):
        state = machine.current_state[1]
        allowed = {t[0]: t[1] for t in machine.available_transitions}
        tid, label = request.transition.id, request.transition.label
        ok = label in allowed.values() if label else tid in allowed
        if not ok:
            names = ', '.join(f'{k} ({v})' for k, v in sorted(allowed.items())) or 'none'
            node.get_logger().warning(
                f"refused lifecycle transition {label or tid!r} in state '{state}': the "
                f'transitions from there are {names}', throttle_duration_sec=1.0)
            response.success = False
            return response
        try:
            return original(request, response)
        except Exception as err:  # noqa: B902 - a request must never end the node
            node.get_logger().error(f'lifecycle transition {label or tid!r} failed: '
                                    f'{type(err).__name__}: {err}')
            response.success = False
            return response

    service.callback = change_state


def subscribe_estop(node, callback, callback_group=None):
    """Hear cdpc/estop from any publisher: callback(msg) once per message, in send order.

    A latched (transient local) subscription gets a stop sent before this node started; a volatile
    best-effort one matches every other publisher (``ros2 topic pub`` without QoS options, a button
    node), which the latched one alone would silently not match. A latched publisher reaches both:
    a message older (by its source timestamp) than the last one handed on is dropped, so that the
    second copy of a stop cannot follow its release. The node's executor must hand message
    info to callbacks: rclpy's SingleThreadedExecutor or MultiThreadedExecutor (the EventsExecutor
    of rclpy 7.1.6 raises SystemError on such a callback).
    """
    lock = threading.Lock()
    last = [-1]

    def on_estop(msg, info):
        stamp = info['source_timestamp']
        with lock:
            if stamp < last[0]:
                return
            last[0] = stamp
        callback(msg)

    # each publisher matches one of the two: rclpy's warning about the other is noise
    quiet = SubscriptionEventCallbacks(incompatible_qos=lambda event: None)
    return [node.create_subscription(Bool, 'cdpc/estop', on_estop, qos,
                                     callback_group=callback_group, event_callbacks=quiet)
            for qos in ESTOP_LISTEN_QOS]


#: Exit status of a node that could not start (a parameter that is not physical, ...).
EXIT_BAD_START = 1


def run(node_factory, args=None, threads=1):
    """Spin a node until SIGINT or SIGTERM, clean up, and return the exit status.

    The Jazzy pattern, with the signals handled here.

    rclpy.init returns None on Jazzy, so try/finally with try_shutdown. rclpy's own signal
    handlers are not installed: SIGINT and SIGTERM only set a flag that the spin loop checks
    every SHUTDOWN_POLL_S, so the node's ``close_on_exit`` (the bridge's goodbye to its drives)
    runs with the context still up, and a second signal (ros2 launch and a terminal both send
    SIGINT) cannot interrupt it. The executor is shut down before rclpy so no thread is left
    inside spin(). A node that cannot start (ValueError or DriveError from its constructor)
    logs why and returns EXIT_BAD_START without a traceback.
    """
    import signal
    import threading

    from rclpy.logging import get_logger
    from rclpy.signals import SignalHandlerOptions

    from .drives.errors import DriveError

    from . import loop

    loop.SHARE_PRIORITY = True      # the process is the node's: its control loop raises it
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    status = 0
    try:
        node = node_factory()
        executor = make_executor(node, threads)
        executor.add_node(node)
        # the start-up objects (modules, the node) live as long as the process: moved out of the
        # collector's reach, a full collection no longer stalls a control thread for 10-25 ms
        gc.freeze()
        while not stop.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=SHUTDOWN_POLL_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, DriveError) as err:
        if node is not None:
            raise
        get_logger('cdpc_ros').fatal(f'cannot start: {err}')
        status = EXIT_BAD_START
    finally:
        for sig in previous:        # the goodbye below is not to be interrupted
            signal.signal(sig, lambda *_: None)
        if node is not None:
            close = getattr(node, 'close_on_exit', None)
            if close is not None:   # e.g. the bridge stops its drives and closes the bus
                close()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        # what the node held (ruckig trajectories of a plan, ...) goes before the interpreter:
        # nanobind reports instances that are still alive at exit as leaks
        node = executor = None
        gc.unfreeze()
        gc.collect()
        # ignored to the exit: ros2 launch forwards its own SIGINT after the terminal's, and one
        # that came after a restored default handler ended the process as killed (exit code -2)
        for sig in previous:
            signal.signal(sig, signal.SIG_IGN)
    return status
