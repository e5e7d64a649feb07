"""The direct backend's lockstep steps, computed in one loop rather than delivered.

Once the handshake has left step 0 (its messages went through the transport, as over
DDS), every step is the same exchange: the plant writes state k, the controller the state
names answers it, the plant holds that force over the step.  As messages, each step cost
~80 us of queueing, serializing and recording, several times the loop's own work.  Here
the nodes' own methods are called in that order (PlantNode.next_state and integrate,
ControllerNode.answer) and every message of a recorded topic is kept as a row (its layout,
stamp and numbers, cdr.py), serialized and written a block at a time
(BagWriter.write_block).  The nodes write the messages of a delivered run, so the bag is
the same, message for message (tests/ros/test_direct_backend.py).

What this loop does not do it hands back to the transport, which goes on with messages:
a state that no controller, or more than one, may answer (controllers side by side with
none active); a controller that does not answer (it has ended the run); a graph whose step
topics have readers other than the loop's own (then nothing is computed: on the direct
backend the nodes do not follow /clock, launcher/config.py).
"""

import time

import numpy as np

from .cdr import LAYOUTS
from .timebase import NS_PER_S
from .topics import COMMAND, STATE, STEP_TOPIC_TYPES

BLOCK_STEPS = 4096  # rows kept before they are written: about 1.5 MB of messages


class TopicRows:
    """The messages of one recorded topic kept since the last block, as columns: stamps,
    the numbers of each (flat), and where a run of one layout starts (a switch changes the
    state's frame_id, its layout)."""

    def __init__(self, topic, serializer):
        self.topic, self.serializer = topic, serializer
        self.layout = LAYOUTS[STEP_TOPIC_TYPES[topic]]
        self.forget()

    def forget(self):
        self.sec, self.nanosec, self.numbers = [], [], []
        self.starts = []  # (first row, its numbers' first index, layout key)

    def keep(self, message):
        key, sec, nanosec, numbers = self.layout(message)
        if not self.starts or key != self.starts[-1][2]:
            self.serializer.template(self.topic, key, message)  # a new layout: made once
            self.starts.append((len(self.sec), len(self.numbers), key))
        self.sec.append(sec)
        self.nanosec.append(nanosec)
        self.numbers += numbers

    def blocks(self):
        """(times in ns, payloads) of each run of one layout, and forget them."""
        ends = [start[:2] for start in self.starts[1:]] + [(len(self.sec), len(self.numbers))]
        for (first, first_number, key), (end, end_number) in zip(self.starts, ends):
            sec = np.array(self.sec[first:end], dtype=np.int64)
            nanosec = np.array(self.nanosec[first:end], dtype=np.int64)
            numbers = np.array(self.numbers[first_number:end_number], dtype=np.float64)
            yield sec * NS_PER_S + nanosec, \
                self.serializer.templates[(self.topic, key)].fill_block(
                    sec, nanosec, numbers.reshape(len(sec), -1))
        self.forget()


class ComputedSteps:
    """Steps 1..N of one lockstep run on a DirectTransport, its nodes called directly."""

    def __init__(self, transport, nodes, plant):
        self.transport, self.plant = transport, plant
        self.controllers = [node for node in nodes if hasattr(node, 'answer')]
        self.recorder = next(node for node in nodes if node.role == 'recorder')
        self.topics = {topic: TopicRows(topic, transport.serializer)
                       for topic in self.recorder.counts if topic in STEP_TOPIC_TYPES}

    @classmethod
    def applies(cls, transport, nodes) -> bool:
        """Whether the step topics have no readers but the recorder (raw), the controllers
        (the state) and the plant (the command): the exchange this loop computes."""
        controllers = {id(node) for node in nodes if hasattr(node, 'answer')}
        if not controllers or not any(node.role == 'recorder' for node in nodes):
            return False
        for topic in STEP_TOPIC_TYPES:
            readers = [s for s in transport.subscriptions[topic] if not s.raw]
            if topic == STATE:
                if any(id(getattr(s.callback, '__self__', None)) not in controllers
                       for s in readers):
                    return False
            elif topic != COMMAND and readers:
                return False
        return True

    def kept(self, outgoing):
        """(TopicRows, message) of each recorded message among (publisher, message) pairs."""
        return [(self.topics[publisher.topic], message) for publisher, message in outgoing
                if publisher.topic in self.topics]

    def run(self):
        """From the plant's present step (not yet sent) until the run ends or the loop
        hands back to the transport."""
        plant, grid = self.plant, self.plant.grid
        answers = {controller.get_name(): (controller, self.kept(controller.outgoing))
                   for controller in self.controllers}
        alone = next(iter(answers.values())) if len(answers) == 1 else (None, ())
        plant_kept, state, steps = self.kept(plant.outgoing), plant.state_msg, 0
        try:
            while True:
                plant.next_state()
                frame = state._header._frame_id
                controller, controller_kept = answers.get(frame, (None, ())) if frame \
                    else alone
                if controller is None or controller.done.done():
                    self.flush()
                    plant.publish_state()  # as a message: the transport takes it from here
                    return
                for rows, message in plant_kept:
                    rows.keep(message)
                if not controller.answer(grid.stamp_ns(plant.k), state._header._stamp,
                                         *plant.measured):
                    return  # unanswered, as over DDS: the plant's timeouts take it from here
                for rows, message in controller_kept:
                    rows.keep(message)
                steps += 1
                if steps % BLOCK_STEPS == 0:
                    self.flush()
                if not plant.integrate(controller.command_msg.wrench.force.x):
                    return  # the run has ended: the plant has said so through the transport
        finally:
            self.flush()
            self.awake()

    def flush(self):
        """Write the rows kept into the bag, and count them as the recorder counts what it
        records."""
        recorder = self.recorder
        for topic, rows in self.topics.items():
            for times_ns, payloads in rows.blocks():
                if recorder.write_failed:
                    continue
                try:
                    recorder.writer.write_block(topic, times_ns, payloads)
                except OSError as error:
                    recorder.disk_failure(error)
                    continue
                recorder.counts[topic] += len(times_ns)
                recorder.stamps[topic].add_newest(times_ns.tolist())

    def awake(self):
        """Every node saw the plant and the recorder alive just now, as each step's
        messages would have told it: their timeouts count from the end of this loop."""
        for node in self.transport.nodes:
            node.plant_active()
        self.plant.recorder_seen = self.plant.last_progress = time.monotonic()
