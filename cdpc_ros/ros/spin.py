# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A node as its own process: the executor that spins it, signals, exit status, real time."""

import gc
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.executors import SingleThreadedExecutor
try:
    from rclpy.experimental import EventsExecutor
except ImportError:          # rclpy < 7.1.4: Jazzy installations from before April 2025
    EventsExecutor = None

from cdpc_ros.timing.loop import claim_process


#: Longest time run() waits before it checks again whether its context was shut down (s).
SHUTDOWN_POLL_S = 0.25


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


def report_loop_error(node, loop, what, err):
    """Log a failed cycle of a PeriodicLoop; stop the loop quietly once rclpy is shutting down."""
    if not rclpy.ok():   # SIGINT / SIGTERM: the node's close_on_exit does the rest
        loop.stop()
        return
    node.get_logger().error(f'{what} failed: {type(err).__name__}: {err}',
                            throttle_duration_sec=1.0)


#: Executors a node can choose with its read-only ``executor`` parameter
#: (:func:`executor_row`): rclpy's SingleThreadedExecutor, or rclpy's
#: EventsExecutor (rclpy.experimental, in Jazzy since rclpy 7.1.4), which dispatches from C++
#: instead of rebuilding a wait set of every entity in Python at each wake.
EXECUTORS = {'single': 'SingleThreadedExecutor', 'events': 'EventsExecutor'}


def executor_row(default):
    """Return the table row of the read-only ``executor`` parameter that :func:`run` spins by.

    A row of cdpc_ros.ros.parameters.declare_table; its value is a key of :data:`EXECUTORS`.
    """
    return ('executor', default, "executor that spins this node: 'single' (rclpy's "
            "SingleThreadedExecutor) or 'events' (rclpy.experimental.EventsExecutor: less "
            'Python per wake)', dict(read_only=True, values=tuple(EXECUTORS)))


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


#: Exit status of a node that could not start (a parameter that is not physical, ...).
EXIT_BAD_START = 1


def start_error(err):
    """Say in one line why a node could not start.

    A ValueError's text, or rclpy's refusal of a parameter (a wrong type, a value outside its
    descriptor's range) with the parameter's name first.
    """
    text = ' '.join(str(err).split())
    if isinstance(err, ParameterException) and ': ' in text:
        text, name = text.rsplit(': ', 1)       # rclpy puts the parameter's name last
        return f'parameter {name}: {text}'
    return text


def run(node_factory, args=None, threads=1):
    """Spin a node until SIGINT or SIGTERM, clean up, and return the exit status.

    The Jazzy pattern, with the signals handled here.

    rclpy.init returns None on Jazzy, so try/finally with try_shutdown. rclpy's own signal
    handlers are not installed: SIGINT and SIGTERM only set a flag that the spin loop checks
    every SHUTDOWN_POLL_S, so the node's ``close_on_exit`` (the bridge's goodbye to its drives)
    runs with the context still up, and a second signal (ros2 launch and a terminal both send
    SIGINT) cannot interrupt it. The executor is shut down before rclpy so no thread is left
    inside spin(). A node that cannot start (a ValueError from its constructor)
    logs why in one line (:func:`start_error`) and returns EXIT_BAD_START without a traceback;
    so does one whose parameter file rclpy refuses (a wrong type, a value out of range).
    """
    import signal

    from rclpy.logging import get_logger
    from rclpy.signals import SignalHandlerOptions

    claim_process()      # the process is the node's: its real-time loops raise its threads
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
    except (ValueError, ParameterException) as err:
        if node is not None:
            raise
        get_logger('cdpc_ros').fatal(f'cannot start: {start_error(err)}')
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
