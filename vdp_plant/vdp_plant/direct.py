"""The loop without DDS: a run's nodes in one process, their topics delivered in it.

The direct backend runs the very node classes of a DDS run (their parameters, run info,
handshake, stepping, perturbations, switching and recording), built in a ROS context of
their own and never spun.  What a node publishes goes straight to the callbacks of the
nodes that subscribe to it, in the order it was published (a queue, not a call stack:
a run of 5,001 steps would otherwise nest 5,001 calls deep), and the recorder gets each
message serialized (cdr.py), as DDS hands a raw subscription its samples.  So a direct
bag holds the DDS bag's messages, byte for byte.

After the handshake, the lockstep steps themselves are not delivered but computed
(computed_steps.py): the same nodes' methods, called in the order their messages would
call them, the recorded messages written a block at a time.

Timers (the resends, heartbeats and timeouts that guard a loop over DDS, the recorder's
closing check) fire only when nothing is left to deliver, on a clock of their own that
jumps to the next one due.  In lockstep the loop never waits, so during a run they never
fire; once the last step is in, the recorder's closing check does.  Their conditions read
the real clock: a loop that stalls (a controller that never answers) ends by the same
timeouts as over DDS.
"""

import heapq
import itertools
from collections import defaultdict, deque

from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message

from .cdr import Serializer
from .computed_steps import ComputedSteps
from .protocol import refused

LATCHED_DEPTH = 16  # what a late subscriber to a latched topic gets, as LATCHED_QOS keeps


class DirectPublisher:
    """A publisher whose messages go to the transport; the API of rclpy's that nodes use."""

    def __init__(self, transport, topic, latched):
        self.transport, self.topic, self.latched = transport, topic, latched

    def publish(self, msg):
        self.transport.publish(self, msg)

    def wait_for_all_acked(self, timeout=None):  # noqa: ARG002 - delivered in order, in process
        return True

    def get_subscription_count(self):
        return len(self.transport.subscriptions[self.topic])


class DirectSubscription:
    def __init__(self, topic, callback, raw):
        self.topic, self.callback, self.raw = topic, callback, raw
        self.alive = True


class DirectTimer:
    """A periodic timer on the transport's own clock (rclpy's Timer API as nodes use it)."""

    def __init__(self, period_s, callback):
        self.period_s, self.callback = period_s, callback
        self.canceled = False

    def cancel(self):
        self.canceled = True

    def is_canceled(self):
        return self.canceled


class DirectTransport:
    """The topics of one run's nodes, in one process."""

    def __init__(self, compiled: bool = False):
        self.compiled = compiled  # the lockstep steps by compiled twins where they apply
        self.subscriptions = defaultdict(list)
        self.publisher_counts = defaultdict(int)
        self.latched = defaultdict(lambda: deque(maxlen=LATCHED_DEPTH))
        self.queue = deque()
        self.timers = []  # heap of (due, order, DirectTimer)
        self.now = 0.0
        self.order = itertools.count()
        self.serializer = Serializer()
        self.versions = {}  # id(message): how many times it was published
        self.raw_topics = {}  # topic: whether a subscriber takes it serialized
        self.nodes = []  # those spun
        self.lockstep = None  # (plant, force of step 0): the steps to compute next

    def publisher(self, topic, qos):
        self.publisher_counts[topic] += 1
        return DirectPublisher(self, topic, latched(qos))

    def subscription(self, topic, callback, qos, raw):
        subscription = DirectSubscription(topic, callback, raw)
        self.subscriptions[topic].append(subscription)
        self.raw_topics[topic] = any(s.raw for s in self.subscriptions[topic])
        if latched(qos):  # TRANSIENT_LOCAL: a late joiner gets what was kept
            self.queue.extend((subscription, self.payload(subscription, msg), None, None)
                              for msg in self.latched[topic])
        return subscription

    def unsubscribe(self, subscription):
        subscription.alive = False
        self.subscriptions[subscription.topic].remove(subscription)
        self.raw_topics[subscription.topic] = any(
            s.raw for s in self.subscriptions[subscription.topic])

    def timer(self, period_s, callback):
        timer = DirectTimer(period_s, callback)
        heapq.heappush(self.timers, (self.now + period_s, next(self.order), timer))
        return timer

    def publish(self, publisher, msg):
        """Queue `msg` for every subscriber of its topic: the message itself, or its CDR
        bytes (serialized now) where the subscription is raw or any subscriber is."""
        subscriptions = self.subscriptions[publisher.topic]
        if publisher.latched:
            self.latched[publisher.topic].append(msg)
        if not subscriptions:
            return
        raw = self.serializer.serialize(publisher.topic, msg) \
            if self.raw_topics[publisher.topic] else None
        version = self.versions[id(msg)] = self.versions.get(id(msg), 0) + 1
        for subscription in subscriptions:
            self.queue.append((subscription, raw if subscription.raw else msg, version, raw))

    def payload(self, subscription, msg):
        return self.serializer.serialize(subscription.topic, msg) if subscription.raw else msg

    def deliver(self, subscription, payload, version, raw):
        """Hand a queued message to its subscriber.  Nodes write their messages in place
        and publish them again each step: a message published again since it was queued
        (a resent state, answered late) is handed over as it was when it was published,
        as a DDS sample would be."""
        if raw is not None and payload is not raw and self.versions[id(payload)] != version:
            payload = deserialize_message(raw, type(payload))
        subscription.callback(payload)

    def fire_next_timer(self) -> bool:
        """Fire the next timer due (periodic ones are due again a period later); False
        when there is none."""
        while self.timers:
            due, _, timer = heapq.heappop(self.timers)
            if timer.canceled:
                continue
            self.now = due
            heapq.heappush(self.timers, (due + timer.period_s, next(self.order), timer))
            timer.callback()
            return True
        return False

    def compute_lockstep(self, plant):
        """The plant has left step 0 for state 1: once nothing is left to deliver, its
        steps are computed from there (computed_steps.py), or, where they cannot be, go
        on by messages as over DDS."""
        self.lockstep = plant

    def run_lockstep(self):
        plant, self.lockstep = self.lockstep, None
        if ComputedSteps.applies(self, self.nodes):
            ComputedSteps(self, self.nodes, plant).run()
        else:
            plant.publish_step()

    def spin_until_done(self, nodes):
        """Deliver until every node is done or one refuses its configuration (exit 2); the
        exit code, as protocol.spin_until_done gives it (130 on Ctrl-C), the nodes closed."""
        queue, self.nodes = self.queue, nodes
        try:
            while True:
                while queue:
                    subscription, payload, version, raw = queue.popleft()
                    if subscription.alive:
                        self.deliver(subscription, payload, version, raw)
                if self.lockstep is not None:
                    self.run_lockstep()
                    continue
                if all(node.done.done() for node in nodes) or refused(nodes) or \
                        not self.fire_next_timer():
                    break
        except KeyboardInterrupt:
            return 130
        finally:
            for node in nodes:
                node.close()
        return max((node.exit_code for node in nodes), default=0)


def latched(qos) -> bool:
    return getattr(qos, 'durability', None) == DurabilityPolicy.TRANSIENT_LOCAL
