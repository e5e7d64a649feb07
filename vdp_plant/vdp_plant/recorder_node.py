"""The recorder node: every topic of the run, serialized, into a rosbag2 MCAP bag.

Message time is the simulated time (the message's own stamp), so the same
run gives the same bag.  Resent messages (the handshake, a stalled step) are recognised by
their stamp and written once.  The bag is closed when the plant announces the
end of the run, on Ctrl-C or SIGTERM, or when the plant falls silent.
"""

import errno
import json
import shutil
import time
from functools import partial

from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from .bag import BagWriter, cdr_stamp_ns, offered_qos
from .bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION
from .drained import DrainedSubscriptions
from .errors import ParameterError
from .protocol import (
    FAILED_ACK_TIMEOUT_S,
    PROGRESS_PERIOD_S,
    PROGRESS_QOS,
    LoopNode,
    main_for,
    message_type,
    parse_json_message,
    qos_for,
    stamp_from_ns,
)
from .run_info import (
    LAUNCH_KEY,
    RECORDER_KEY,
    RECORDER_WAITED,
    STATUS_KEY,
    RecorderSummary,
    RunStatus,
    info_key,
    stats_key,
)
from .topics import (
    COMMAND,
    DEFAULT_RECORDED_TOPICS,
    DESIRED,
    LATCHED_TOPIC_TYPES,
    RECORDER_NODE,
    RECORDER_PROGRESS,
    RUN_INFO,
    RUN_STATS,
    RUN_STATUS,
    STATE,
    STEP_TOPIC_TYPES,
    TOPIC_TYPES,
    NewStamps,
    parse_json,
)
from .validation import finite_number, one_of


class RecorderNode(LoopNode):
    role = 'recorder'

    def __init__(self, **node_options):
        super().__init__(RECORDER_NODE, **node_options)
        bag = self.parameter('bag', '', 'path of the rosbag2 directory to create')
        topics = list(self.parameter(
            'topics', DEFAULT_RECORDED_TOPICS, 'topics to record, beside those the plant '
            'announces in its run info (the true state, the timing)'))
        self.require_info = list(self.parameter(
            'require_info', ['plant', 'controller'],
            'roles whose run info must be in the bag before the run may start'))
        self.close_timeout = finite_number('close_timeout', self.parameter(
            'close_timeout', 5.0, 'wall seconds to wait for late messages after the run ends'),
            positive=True)
        compression = one_of('compression', self.parameter(
            'compression', DEFAULT_COMPRESSION,
            f"chunk compression of the bag's MCAP file: {', '.join(COMPRESSIONS)}"),
            tuple(COMPRESSIONS))
        launch = self.parameter('launch', '', "JSON of how the run was started (composed, "
                                "CPU load, real-time priority), kept in the bag's metadata")
        if not bag:
            raise ParameterError('bag: must name the bag directory to create')
        if launch and parse_json(launch) is None:
            raise ParameterError(f'launch: must be a JSON object, got {launch!r}')
        unknown = [topic for topic in topics if topic not in TOPIC_TYPES]
        if unknown:
            raise ParameterError(f"topics: unknown topic {unknown[0]!r}; known: "
                                 f"{', '.join(TOPIC_TYPES)}")
        self.require_controllers = self.parameter(
            'require_controllers', 1, 'controllers whose /vdp/command and /vdp/desired '
            'writers must be discovered before the run may start (its controllers side by '
            'side: a writer found after a switch to it would lose what it sent before)')
        self.require_stats = list(self.parameter(
            'require_stats', ['plant', 'controller'],
            'roles whose timings to wait for (close_timeout at most) after a finished run'))
        self.final_status = None
        self.write_failed = False
        self.stats = {}
        self.watch_plant(self.on_run_end)
        self.reject_unknown_parameters()
        # Last: a refused configuration leaves nothing on disk.
        self.writer = BagWriter(bag, compression)
        if launch:
            self.writer.set_custom_data(LAUNCH_KEY, launch)
        self.step_topics, self.stamps, self.counts = [], {}, {}
        self.infos = {}
        self.ready = False
        self.waiting_for = None  # what check_ready last found missing
        # Over DDS the step topics are taken in batches (drained.py); the direct backend
        # delivers them to callbacks, with no executor to save.
        self.drained = DrainedSubscriptions(self) if self.transport is None else None
        self.latched_subscription(String, RUN_STATS, self.on_stats)
        self.progress_pub = self.create_publisher(message_type(RECORDER_PROGRESS),
                                                  RECORDER_PROGRESS, PROGRESS_QOS)
        self.progress_msg = message_type(RECORDER_PROGRESS)()
        self.wall_timer(PROGRESS_PERIOD_S, self.publish_progress)
        for topic in topics:
            self.record(topic)

    def record(self, topic):
        """Record `topic` from now on: a connection in the bag, a subscription, and for a step
        topic a place in the readiness and completeness checks."""
        qos = qos_for(topic)
        self.writer.add_topic(topic, TOPIC_TYPES[topic], offered_qos(
            qos.history.name, qos.depth, qos.reliability.name, qos.durability.name))
        self.counts[topic] = 0
        if topic in STEP_TOPIC_TYPES:
            self.step_topics.append(topic)
            self.stamps[topic] = NewStamps()
        callback = (self.on_info if topic == RUN_INFO else self.on_status
                    if topic == RUN_STATUS else self.on_step_message)
        handler = partial(callback, topic)  # callback(topic, raw)
        if self.drained and topic in STEP_TOPIC_TYPES:
            self.drained.subscribe(message_type(topic), topic, qos, handler)
        elif topic in LATCHED_TOPIC_TYPES:
            self.latched_subscription(message_type(topic), topic, handler, raw=True)
        else:
            self.create_subscription(message_type(topic), topic, handler, qos, raw=True)

    def record_announced(self, info):
        """Record the step topics a peer says it publishes (the plant's true state under a
        sensor perturbation, its timing on the wall clock): what is recorded follows what is
        published.  They come before step 0 is held, so no step of them is lost: the plant
        resends state 0, and with it these, until this recorder is ready."""
        for topic in info.get('topics', ()):
            if topic in self.counts or self.ready:
                continue
            if topic not in STEP_TOPIC_TYPES:
                self.get_logger().warning(f'{info.get("node")} announces the unknown topic '
                                          f'{topic!r}: not recorded')
                continue
            self.record(topic)

    def publish_progress(self):
        """The heartbeat: the stamp of the last state recorded."""
        stamp_from_ns(max(self.stamps[STATE].last if STATE in self.stamps else 0, 0),
                      self.progress_msg.clock)
        self.progress_pub.publish(self.progress_msg)

    def on_step_message(self, topic, raw):
        if topic == STATE:
            self.plant_active()  # a resent state too: the plant is alive in a long handshake
        ns = cdr_stamp_ns(raw)
        if not self.stamps[topic].add(ns):
            if not self.ready:  # the handshake's resent state 0: writers may be found since
                self.check_ready()
            return  # resent (handshake or stalled step): already recorded
        try:
            self.writer.write(topic, ns, raw)
        except OSError as error:
            self.disk_failure(error)
            return
        self.counts[topic] += 1
        if not self.ready:
            self.check_ready()

    def on_info(self, topic, raw):
        info = json.loads(deserialize_message(raw, String).data)
        role = info.get('role', '?')
        self.infos[role] = info
        if role == 'plant':
            self.record_announced(info)
        self.writer.write(topic, 0, raw)
        self.writer.set_custom_data(info_key(role), info)
        self.counts[topic] += 1
        if not self.ready:
            self.check_ready()

    def on_status(self, topic, raw):
        status = json.loads(deserialize_message(raw, String).data)
        self.writer.write(topic, round(float(status.get('t', 0.0)) * 1e9), raw)
        self.writer.set_custom_data(STATUS_KEY, status)
        self.counts[topic] += 1

    def on_stats(self, msg):
        stats = parse_json_message(msg)
        if stats and 'role' in stats:
            self.stats[stats['role']] = stats
            self.writer.set_custom_data(stats_key(stats['role']), stats)

    def check_ready(self):
        """Announce readiness once step 0 is held on every step topic, and the run info of
        every required role: then every data path into the bag has carried a message."""
        self.waiting_for = self.readiness_gaps()
        if not self.waiting_for:
            self.ready = True
            self.announce(bag=str(self.writer.path))

    def readiness_gaps(self, count_writers=True):
        """What this recorder still waits for before it announces itself; the controllers'
        writers are counted last, once nothing else is missing (a graph query)."""
        gaps = [f'step 0 of {topic}' for topic in self.step_topics if not self.counts[topic]]
        gaps += [f'the run info of the {role}' for role in self.require_info
                 if role not in self.infos]
        if gaps or not count_writers:
            return gaps
        return [f'{self.require_controllers} writer(s) of {topic}' for topic in (COMMAND, DESIRED)
                if self.count_publishers(topic) < self.require_controllers]

    def on_run_end(self, status):
        """The plant has announced the end: wait until every step's messages are in."""
        if self.final_status is not None:
            return
        self.final_status = RunStatus.from_dict(status)
        self.final_status_at = time.monotonic()
        self.deadline = self.final_status_at + self.close_timeout
        self.wall_timer(0.01, self.try_close)

    def missing(self, lost_last_command=False):
        """The step topics that do not yet hold what the final status promises
        (RunStatus.expected_messages says what `lost_last_command` allows)."""
        status = self.final_status
        return [f'{topic} has {self.counts[topic]} of {status.steps}' for topic in self.step_topics
                if self.counts[topic] < status.expected_messages(topic, lost_last_command)]

    def take_drained(self):
        """Take the step messages that have arrived now, not at the next drain."""
        if self.drained:
            self.drained.drain()

    def try_close(self):
        if self.done.done():
            return
        self.take_drained()
        gaps = self.missing()
        no_stats = [role for role in self.require_stats if role not in self.stats] \
            if self.final_status.state == 'finished' else []
        now = time.monotonic()
        expired = now > self.deadline
        # A live peer's late message is in well before the plant stops waiting for its own
        # acknowledgements; past that, a command that is still missing never will come.
        lost_last = gaps and now > self.final_status_at + FAILED_ACK_TIMEOUT_S and \
            not self.missing(lost_last_command=True)
        complete = (f'bag complete: {self.writer.path} ({self.counts.get(STATE, 0)} states, '
                    f'run {self.final_status.state})')
        if lost_last:
            self.finish(0, f"{complete}; the controller's last command reached the plant only: "
                        f"{'; '.join(gaps)}")
        elif gaps and expired:
            self.finish(1, f"bag incomplete after {self.close_timeout:g} s: {'; '.join(gaps)}")
        elif not gaps and (not no_stats or expired):
            # Timings are a courtesy: a bag without them is still complete.
            self.finish(0, complete + (f"; no timings from {', '.join(no_stats)}"
                                       if no_stats else ''))

    def disk_failure(self, error):
        """The bag cannot be written (ENOSPC: the disk is full): end with that cause; what
        the MCAP holds up to its last complete chunk stays readable."""
        self.write_failed = True
        cause = 'disk full' if error.errno == errno.ENOSPC else 'cannot write the bag'
        self.finish(1, f'{cause}: {error}', ack_timeout=FAILED_ACK_TIMEOUT_S)

    def close(self):
        if self.write_failed:
            return  # finalizing would write again; the MCAP stays as it is
        if not self.done.done():  # stopped (Ctrl-C, a silent plant): keep what has come
            self.take_drained()
        if not self.ready:
            # The run never started (no complete step 0): leave no bag that looks like a run.
            self.writer.close()
            shutil.rmtree(self.writer.path, ignore_errors=True)
            # As it last looked: the context may be shut down by now (Ctrl-C, SIGTERM), and
            # every message that came since was checked.
            waiting_for = self.waiting_for if self.waiting_for is not None else \
                self.readiness_gaps(count_writers=False)
            waited = ', '.join(waiting_for) or 'no more than it had at the end'
            self.get_logger().warning(f'{RECORDER_WAITED}{waited}; removed {self.writer.path}')
            return
        complete = self.final_status is not None and not self.missing(lost_last_command=True)
        self.writer.set_custom_data(RECORDER_KEY, RecorderSummary(complete, self.counts).to_dict())
        self.writer.close()

    def destroy_node(self):
        if self.drained:
            self.drained.destroy()
        super().destroy_node()


main = main_for(RecorderNode)
