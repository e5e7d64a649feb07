"""The lockstep loop protocol over ROS: message classes, QoS and the node base class.

Every node of a run (plant, controllers, recorder) derives from LoopNode, so
parameter declaration, run-info announcements, exit handling and `main()` are
written once.

The handshake before step 0, which makes DDS discovery safe without knowing
the graph's shape: the plant publishes state 0 again every `resend_period`
until it has both the command for stamp 0 and the recorder's run info; the
recorder announces itself only once it holds step 0 on every topic it records.
That proves every data path with real data.  Later, a state that goes
unanswered for `resend_period` is sent again too (a controller just switched
to may not have had it).  Receivers ignore what they already have, by stamp,
so a resent message changes nothing.
"""

import contextlib
import ctypes
import json
import os
import sys
import threading
import time

import rclpy
import rclpy.clock
import rclpy.duration
import rclpy.parameter
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError  # noqa: F401 - publish() raises it; no public home
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from . import __version__
from .errors import ParameterError
from .node_logger import NodeLogger
from .parameters import PLANT_TIMEOUT
from .run_info import RunInfo, RunStats
from .teardown import bounded_teardown, enable_stack_dumps, exit_now
from .topics import (
    FINAL_STATES,
    LATCHED_TOPIC_TYPES,
    PROTOCOL_TOPIC_TYPES,
    RUN_INFO,
    RUN_STATS,
    RUN_STATUS,
    TOPIC_TYPES,
    parse_json,
    split_ns,
    stamp_ns,
)

MESSAGE_CLASSES = {'rosgraph_msgs/msg/Clock': Clock, 'sensor_msgs/msg/JointState': JointState,
                   'geometry_msgs/msg/WrenchStamped': WrenchStamped,
                   'trajectory_msgs/msg/JointTrajectory': JointTrajectory,
                   'std_msgs/msg/String': String}


def message_type(topic):
    """The message class of one of the loop's topics."""
    return MESSAGE_CLASSES[TOPIC_TYPES.get(topic) or PROTOCOL_TOPIC_TYPES[topic]]


# Reliable and KEEP_ALL: a slow reader slows the writer down, it never loses
# a sample.  Run info and status are latched for late joiners.
STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=16,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Heartbeats: the latest one alone matters, and a reader that stops must never slow the writer.
PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
PROGRESS_PERIOD_S = 0.25  # of the recorder's heartbeat

ACK_TIMEOUT_S = 5.0  # at most, for a node's last messages to be acknowledged
# ... after a failure: a peer that stopped answering never acknowledges.
FAILED_ACK_TIMEOUT_S = 0.5

# A test hook: 'ROLE' (or 'any') makes that node's destroy_node block, as a hung teardown
# does; 'ROLE:gil' makes it block holding the GIL, as rcl's participant destruction does.
HANG_TEARDOWN_VARIABLE = 'VDP_TEST_HANG_TEARDOWN'


def qos_for(topic):
    return LATCHED_QOS if topic in LATCHED_TOPIC_TYPES else STEP_QOS


# The writers below set the slots rosidl's generated classes keep each field in (its name
# after an underscore), not the properties in front of them: a property checks the value's
# type and range, ~0.4 us a field, several times a step in every node, for values that
# are ints of the time grid and floats of the loop.  (cdr.py reads the same slots.)

def stamp_from_ns(ns: int, stamp=None):
    """A builtin_interfaces/Time for `ns` nanoseconds, written into `stamp` if given."""
    stamp = stamp if stamp is not None else Time()
    stamp._sec, stamp._nanosec = split_ns(int(ns))
    return stamp


def copy_stamp(stamp, into):
    """Write `stamp`'s time into the Time `into`: a message's field set to another's stamp
    would share that object, and change when its owner writes the next one in place (in
    one process, before the message is read: vdp_plant.direct)."""
    into._sec, into._nanosec = stamp._sec, stamp._nanosec
    return into


def state_message(effort: bool = True):
    """A state (or true state) message of the one joint x, its arrays of one element to be
    written in place by write_state (a field setter validates every new list; an element
    write does not).  The state's effort is the force the actuator applied over the step
    that led to it (0 at t_0): the bag holds the commanded and the applied force side by
    side."""
    return JointState(name=['x'], position=[0.0], velocity=[0.0],
                      effort=[0.0] if effort else [])


def write_state(msg, when, x, v, effort=None, frame_id=None):
    """Write the state (x, v) at `when` (nanoseconds, or a Time to copy) into a message
    from state_message()."""
    if isinstance(when, int):
        stamp_from_ns(when, msg._header._stamp)
    else:
        copy_stamp(when, msg._header._stamp)
    msg._position[0], msg._velocity[0] = x, v
    if effort is not None:
        msg._effort[0] = effort
    if frame_id is not None:
        msg.header.frame_id = frame_id
    return msg


def read_state(msg) -> tuple[int, float, float]:
    """(stamp in ns, x, v) of a state message."""
    return stamp_ns(msg.header.stamp), msg.position[0], msg.velocity[0]


def json_message(payload):
    return String(data=json.dumps(payload, sort_keys=True))


def parse_json_message(msg):
    return parse_json(msg.data)


# rclpy's own parameter: its service is a DDS entity of each node (~0.5 ms to make).
NO_TYPE_DESCRIPTION_SERVICE = rclpy.parameter.Parameter('start_type_description_service',
                                                        value=False)


class LoopNode(Node):
    """A node of the loop: declared parameters, run info, a `done` future."""

    role = 'node'

    def __init__(self, node_name, transport=None, **kwargs):
        # With a `transport` (direct.py), topics and timers are the transport's: the node
        # runs in a loop without DDS.  Set first: rclpy's own __init__ creates some.
        self.transport = transport
        if transport is not None:  # nothing could call the node's services
            kwargs.setdefault('start_parameter_services', False)
            kwargs.setdefault('parameter_overrides', [NO_TYPE_DESCRIPTION_SERVICE])
        super().__init__(node_name, **kwargs)
        self._logger = NodeLogger(self._logger.name)  # what get_logger() gives
        self.done = Future()
        self.exit_code = 0
        self._declared = []
        self._steady_clock = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self._run_info_pub = self.create_publisher(String, RUN_INFO, LATCHED_QOS)
        self._latched_subscriptions = []  # taken on the watchdog too: take_latched()

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        if self.transport is None:
            return super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        return self.transport.publisher(topic, qos_profile)

    def create_subscription(self, msg_type, topic, callback, qos_profile, *, raw=False,
                            **kwargs):
        if self.transport is None:
            return super().create_subscription(msg_type, topic, callback, qos_profile, raw=raw,
                                               **kwargs)
        return self.transport.subscription(topic, callback, qos_profile, raw)

    def destroy_subscription(self, subscription):
        if self.transport is None:
            return super().destroy_subscription(subscription)
        self.transport.unsubscribe(subscription)
        return True

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        if self.transport is None:
            return super().create_timer(timer_period_sec, callback, *args, **kwargs)
        return self.transport.timer(timer_period_sec, callback)

    def latched_subscription(self, msg_type, topic, callback, *, raw=False):
        """A subscription to a latched topic (run info, status, stats) whose messages
        `take_latched()` also takes, on the node's watchdog.  A latched message comes once,
        and the loop waits for some of them (the recorder's run info before step 0, the
        plant's final status): none may wait on the executor's event for it alone.  A
        composed run's plant once waited 30 s for the run info of a recorder that had sent
        it (its bag held it), and nothing else came on that topic to wake it."""
        subscription = self.create_subscription(msg_type, topic, callback, LATCHED_QOS, raw=raw)
        if self.transport is None:  # the direct backend delivers every message itself
            self._latched_subscriptions.append(subscription)
        return subscription

    def take_latched(self):
        """Hand each latched message that has arrived, and that the executor has not
        delivered yet, to its callback (the executor's later take then finds none)."""
        for subscription in self._latched_subscriptions:
            with subscription.handle:
                while (taken := subscription.handle.take_message(
                        subscription.msg_type, subscription.raw)) is not None:
                    subscription.callback(taken[0])

    def count_publishers(self, topic_name):
        if self.transport is None:
            return super().count_publishers(topic_name)
        return self.transport.publisher_counts[topic_name]

    def parameter(self, name, default, description, read_only=True):
        """Declare a parameter (read-only unless said otherwise) with a descriptor and return
        its value."""
        descriptor = ParameterDescriptor(description=description, read_only=read_only)
        self._declared.append(name)
        return self.declare_parameter(name, default, descriptor).value

    def declare(self, parameters):
        """Declare each of a table of parameters (parameters.Parameter, read-only) and
        return {name: value}."""
        return {name: self.parameter(name, parameter.default, parameter.description)
                for name, parameter in parameters.items()}

    def parameters_dict(self):
        """The parameters this node declared through `parameter()`, by name."""
        return {name: self.get_parameter(name).value for name in sorted(self._declared)}

    def reject_unknown_parameters(self):
        """Fail on a parameter given to this node (-p or a params file) that it does not have:
        rclpy would silently ignore it, and a typo would go unnoticed."""
        known = set(self._declared) | {'use_sim_time', 'start_type_description_service'}
        # rclpy has no public accessor for the overrides a node was given (-p, params
        # files): Node keeps them in `_parameter_overrides` alone.
        unknown = sorted(set(self._parameter_overrides) - known)
        if unknown:
            raise ParameterError(
                f"{unknown[0]}: not a parameter of {self.get_name()}; it has "
                f"{', '.join(sorted(self._declared))}")

    def announce(self, **extra):
        """Publish this node's role and effective parameters on the latched run info topic."""
        info = RunInfo(self.role, self.get_fully_qualified_name(), __version__,
                       self.parameters_dict(), extra)
        self._run_info_pub.publish(json_message(info.to_dict()))
        self.get_logger().info(f'configuration: {json.dumps(info.parameters, sort_keys=True)}')

    def wall_timer(self, period_s, callback):
        """A timer on the steady wall clock: timeouts must run on even when /clock stops
        (a node with use_sim_time would otherwise freeze its timers with the simulation)."""
        return self.create_timer(period_s, callback, clock=self._steady_clock)

    def watch_plant(self, on_status):
        """Follow the plant: `on_status(payload)` gets its final run status, and a plant that
        falls silent for `plant_timeout` after its first state ends this node with an error."""
        timeout = float(self.declare(PLANT_TIMEOUT)['plant_timeout'])
        self._plant_timeout = timeout
        self._last_plant_activity = None
        self.latched_subscription(String, RUN_STATUS, self._on_run_status(on_status))
        self.wall_timer(min(0.1, timeout / 4), self._check_plant_alive)

    def plant_active(self):
        self._last_plant_activity = time.monotonic()

    def _on_run_status(self, on_status):
        def callback(msg):
            payload = parse_json_message(msg)
            if payload and payload.get('state') in FINAL_STATES:
                on_status(payload)
        return callback

    def _check_plant_alive(self):
        self.take_latched()
        last = self._last_plant_activity
        if last is not None and not self.done.done() and \
                time.monotonic() - last > self._plant_timeout:
            # Whatever live readers could acknowledge, they have by now: the dead plant
            # would only hold the exit up.
            self.finish(1, f'the plant fell silent: no state for {self._plant_timeout:g} s',
                        ack_timeout=0.5)

    def publish_stats(self, **stats):
        """Publish this node's wall-clock timings once, for the recorder's metadata."""
        publisher = self.create_publisher(String, RUN_STATS, LATCHED_QOS)
        publisher.publish(json_message(RunStats(
            self.role, self.get_fully_qualified_name(), self.get_clock().now().nanoseconds,
            stats).to_dict()))
        publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))

    def finish(self, exit_code=0, message=None, ack_timeout=ACK_TIMEOUT_S):
        """End the node's spin with `exit_code`; a non-zero code logs `message` as an error."""
        if self.done.done():
            return
        # Let every reader get what was published: a participant that goes away drops the
        # samples its reliable writers still hold (the recorder would lose the last steps).
        # A dead reader never acknowledges: `ack_timeout` bounds the whole wait.
        deadline = time.monotonic() + ack_timeout
        for publisher in self.publishers:
            left = max(0.0, deadline - time.monotonic())
            publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=left))
        self.exit_code = exit_code
        if message:
            (self.get_logger().error if exit_code else self.get_logger().info)(message)
        self.done.set_result(exit_code)

    def close(self):
        """Called once when the node stops, whatever the reason: release resources."""

    def destroy_node(self):
        role, _, how = os.environ.get(HANG_TEARDOWN_VARIABLE, '').partition(':')
        if role in (self.role, 'any'):  # the test hook: a teardown that never returns
            if how == 'gil':
                ctypes.PyDLL(None).pause()  # a C call that keeps the GIL
            threading.Event().wait()
        super().destroy_node()


def refused(nodes):
    """Whether a node has refused its configuration (exit 2): in one process, as across
    processes, that ends the whole graph, since its peers would wait for it in vain."""
    return any(node.done.done() and node.exit_code == 2 for node in nodes)


def spin_until_done(nodes, executor=None):
    """Spin `nodes` on one executor until every node is done, one refuses its
    configuration, or Ctrl-C; return the exit code."""
    executor = executor or EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    interrupted = False
    context = nodes[0].context
    try:
        for node in nodes:
            # A finite timeout: EventsExecutor busy-waits forever when given none.
            while not node.done.done() and context.ok() and not refused(nodes):
                executor.spin_until_future_complete(node.done, timeout_sec=0.2)
        interrupted = not context.ok()
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    finally:
        for node in nodes:
            node.close()
    if interrupted:
        return 130
    return max(node.exit_code for node in nodes)


def run_nodes(factories, args=None, context=None, cut_short=exit_now, stuck_code=None,
              transport=None, domain_id=None):
    """Init ROS, build nodes from `factories`, spin them, shut down: a `main()` body.
    With a `context` of its own, the same process can run one graph after another.
    A teardown that hangs once the nodes are done is bounded (teardown.py): it ends in
    `cut_short(exit_code, why)`, or `_exit(stuck_code)` where it holds the GIL; with no
    `cut_short` it is not bounded (a run inside a user's own process).  With a `transport`
    (direct.py) the nodes run without DDS, delivered by it instead of an executor."""
    enable_stack_dumps()
    rclpy.init(args=args, context=context, domain_id=domain_id)
    options = {'context': context} if context is not None else {}
    nodes, code = [], 1
    try:
        try:
            nodes = [factory(**options, **({'transport': transport} if transport else {}))
                     for factory in factories]
        except (ParameterError, ParameterException) as error:
            print(f'error: {str(error).splitlines()[0]}', file=sys.stderr)
            code = 2
            return code
        code = transport.spin_until_done(nodes) if transport else \
            spin_until_done(nodes, EventsExecutor(**options))
        return code
    finally:
        name = nodes[0].get_name() if len(nodes) == 1 else 'composed'
        with bounded_teardown(name, code, cut_short, stuck_code) if cut_short else \
                contextlib.nullcontext():
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown(context=context)


def main_for(node_class):
    """The console-script entry point of a single-node executable."""
    def main(args=None):
        sys.exit(run_nodes([node_class], args))
    return main
