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

Where the run is the paper's loop and the transport asks for it (a large study's graphs,
vdp_bringup/worker.py), the steps between the first of each block and its last are
computed by compiled twins of these methods' functions instead (compiled_steps.py).

What this loop does not do it hands back to the transport, which goes on with messages:
a state that no controller, or more than one, may answer (controllers side by side with
none active); a controller that does not answer (it has ended the run); a graph whose step
topics have readers other than the loop's own (then nothing is computed: on the direct
backend the nodes do not follow /clock, launcher/config.py).
"""

import time

import numpy as np

from .cdr import LAYOUTS, READERS, same_as_layout
from .compiled_steps import CompiledSteps
from .interrupts import WRITING
from .timebase import NS_PER_S
from .topics import COMMAND, STATE, STEP_TOPIC_TYPES

BLOCK_STEPS = 4096  # rows kept before they are written: about 1.5 MB of messages


class TopicRows:
    """The messages of one recorded topic kept since the last block, as rows (sec,
    nanosec, *numbers) read from the message by its reader (cdr.READERS), one after the
    other in one flat list, and where a run of one layout starts: a switch changes the
    state's frame_id, its layout, and the next controller answers with messages of its
    own."""

    def __init__(self, topic, serializer):
        self.topic, self.serializer = topic, serializer
        self.layout = LAYOUTS[STEP_TOPIC_TYPES[topic]]
        self.reader = READERS[STEP_TOPIC_TYPES[topic]]
        self.rows = []  # flat; cleared, not replaced: the loop holds its extend
        self.starts = []  # (first row's first item, layout key, items a row)
        self.tables = []  # rows computed at once (compiled_steps.py), before self.rows

    def use(self, message):
        """The rows from here on are of `message`'s layout."""
        key, _, _, numbers = self.layout(message)
        if self.starts and key == self.starts[-1][1]:
            return
        self.serializer.template(self.topic, key, message)  # a new layout: made once
        if self.starts and self.starts[-1][0] == len(self.rows):
            self.starts.pop()  # no row of the layout before
        self.starts.append((len(self.rows), key, 2 + len(numbers)))

    def check(self, message):
        """The last row is what `message` holds: its reader reads the slots its node writes
        (a field replaced, not written in place, would leave the reader on the old one)."""
        row = tuple(self.rows[-self.starts[-1][2]:])
        if not same_as_layout(row, self.layout(message)):
            raise RuntimeError(f'the computed loop read {row} of {self.topic}, not what its '
                               f'message holds: {self.layout(message)}')

    def add_table(self, table: np.ndarray):
        """Rows computed at once (compiled_steps.py: one layout all along), after those
        kept so far."""
        self.tables.append(self.table(self.rows, self.starts[0][2]))
        self.rows.clear()
        self.tables.append(table)

    @staticmethod
    def table(rows, width) -> np.ndarray:
        # Stamps are exact in float64 (seconds of int32, nanoseconds under 1e9).
        return np.fromiter(rows, np.float64, len(rows)).reshape(-1, width)

    def blocks(self):
        """(times in ns, payloads) of each run of one layout, and forget them."""
        ends = [start[0] for start in self.starts[1:]] + [len(self.rows)]
        for (first, key, width), end in zip(self.starts, ends):
            if end == first and not self.tables:
                continue
            # Read in place where one layout holds them all (a slice is a copy of the list).
            rows = self.rows if end - first == len(self.rows) else self.rows[first:end]
            table = np.concatenate([*self.tables, self.table(rows, width)]) if self.tables \
                else self.table(rows, width)
            sec, nanosec = table[:, 0].astype(np.int64), table[:, 1].astype(np.int64)
            yield sec * NS_PER_S + nanosec, \
                self.serializer.templates[(self.topic, key)].fill_block(
                    sec, nanosec, table[:, 2:])
        self.rows.clear()
        self.tables.clear()
        self.starts = self.starts[-1:]
        if self.starts:
            self.starts[0] = (0, *self.starts[0][1:])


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
        """(TopicRows, message, its reader) of each recorded message among (publisher,
        message) pairs."""
        return [(self.topics[publisher.topic], message,
                 self.topics[publisher.topic].reader(message))
                for publisher, message in outgoing if publisher.topic in self.topics]

    @staticmethod
    def use(kept):
        """The layouts of the messages `kept` (TopicRows.use); (rows' extend, reader) pairs."""
        for rows, message, _ in kept:
            rows.use(message)
        return [(rows.rows.extend, read) for rows, _, read in kept]

    @staticmethod
    def check(kept):
        for rows, message, _ in kept:
            rows.check(message)

    def run(self):
        """From the plant's present step (not yet sent) until the run ends or the loop
        hands back to the transport."""
        plant, grid = self.plant, self.plant.grid
        answers = {controller.get_name(): (controller, self.kept(controller.outgoing))
                   for controller in self.controllers}
        alone = next(iter(answers.values())) if len(answers) == 1 else (None, ())
        plant_kept, state, steps = self.kept(plant.outgoing), plant.state_msg, 0
        frame, controller, keep_plant, keep_answer, check = None, None, (), (), True
        compiled = None  # CompiledSteps, or False where they do not apply
        try:
            while True:
                plant.next_state()
                if state._header._frame_id != frame or controller is None:
                    # The first step, or a switch: who answers, in which layouts.
                    frame = state._header._frame_id
                    controller, controller_kept = answers.get(frame, (None, ())) if frame \
                        else alone
                    keep_plant, keep_answer = self.use(plant_kept), self.use(controller_kept)
                    check = True
                if controller is None or controller.done.done():
                    self.flush()
                    plant.publish_state()  # as a message: the transport takes it from here
                    return
                for keep, read in keep_plant:
                    keep(read())
                if not controller.answer(grid.stamp_ns(plant.k), state._header._stamp,
                                         *plant.measured):
                    return  # unanswered, as over DDS: the plant's timeouts take it from here
                for keep, read in keep_answer:
                    keep(read())
                if check:  # each block's first rows, and a switch's
                    self.check(plant_kept)
                    self.check(controller_kept)
                    check = False
                steps += 1
                if steps % BLOCK_STEPS == 0:
                    self.flush()
                    check = True
                if not plant.integrate(controller.command_msg._wrench._force._x):
                    return  # the run has ended: the plant has said so through the transport
                if compiled is None:  # once the layouts are known: the compiled steps, if any
                    compiled = self.transport.compiled and \
                        CompiledSteps.of(plant, controller, self.topics) or False
                if compiled:  # up to the block's last step, which is computed here
                    steps += compiled.run(BLOCK_STEPS - steps % BLOCK_STEPS - 1)
        finally:
            self.flush()
            self.awake()

    def flush(self):
        """Write the rows kept into the bag, and count them as the recorder counts what it
        records: all of them, or (a Ctrl-C held off until the end) none twice."""
        with WRITING:
            self.write_rows()

    def write_rows(self):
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
