"""The controller side of the loop protocol, shared by every controller node.

A controller answers each state on /vdp/state with the desired trajectory on
/vdp/desired and then the force on /vdp/command (geometry_msgs/WrenchStamped,
force.x = F, stamp = the state's stamp).  Subclasses only say which law.
"""

import time

from trajectory_msgs.msg import JointTrajectoryPoint

from vdp_plant.errors import ParameterError
from vdp_plant.protocol import (
    FAILED_ACK_TIMEOUT_S,
    STEP_QOS,
    LoopNode,
    RCLError,
    copy_stamp,
    message_type,
    read_state,
)
from vdp_plant.timebase import seconds
from vdp_plant.topics import COMMAND, DESIRED, STATE, controller_node
from vdp_plant.validation import check, finite_number, one_of

from .compiled_laws import ANSWERS, compiled_answer
from .laws import GAIN_SETS, Gains, desired_trajectory, resolve_gains
from .parameters import COMMON, GAINS


class ControllerNode(LoopNode):
    role = 'controller'
    controller = None  # the controller's name ('ff', 'c', ...), set by each subclass
    gains = None  # the resolved (Kp, Kd) of a law with feedback, set by declare_gains()

    def __init__(self, **node_options):
        super().__init__(controller_node(self.controller), **node_options)
        common = self.declare(COMMON)
        self.lam = check('lam', common['lam'])
        self.mu = check('mu', common['mu'])
        self.step_delay = finite_number('step_delay', common['step_delay'], nonnegative=True)
        self.force_law = self.make_force_law()

        self.command_pub = self.create_publisher(message_type(COMMAND), COMMAND, STEP_QOS)
        self.desired_pub = self.create_publisher(message_type(DESIRED), DESIRED, STEP_QOS)
        self.create_subscription(message_type(STATE), STATE, self.on_state, STEP_QOS)
        self.watch_plant(self.on_run_end)
        self.command_msg = message_type(COMMAND)()
        self.command_msg.header.frame_id = 'x'
        self.desired_msg = trajectory_message()
        self.outgoing = [(self.desired_pub, self.desired_msg)] + self.extra_outgoing() + \
            [(self.command_pub, self.command_msg)]
        self.last_ns = None
        self.compute_s, self.steps = 0.0, 0
        self.reject_unknown_parameters()
        resolved = {'kp': self.gains.kp, 'kd': self.gains.kd} if self.gains else None
        self.announce(controller=self.controller, resolved_gains=resolved)

    def make_force_law(self):
        """force(t, x, v) of this controller."""
        raise NotImplementedError

    def extra_outgoing(self):
        """(publisher, message) pairs a subclass publishes each step before the command."""
        return []

    def on_state(self, msg):
        self.plant_active()
        if self.done.done():
            return  # ended (a refused configuration): it answers no more, as if it had exited
        if msg.header.frame_id and msg.header.frame_id != self.get_name():
            return  # another controller is active for this step
        ns, x, v = read_state(msg)
        # A resent state is answered with the same messages.
        if ns != self.last_ns and not self.answer(ns, msg.header.stamp, x, v):
            return
        try:
            for publisher, message in self.outgoing:
                publisher.publish(message)
        except RCLError as error:  # a writer's history is full: a reader has stopped
            self.finish(1, f'publishing failed ({error}): a reader stopped acknowledging',
                        ack_timeout=FAILED_ACK_TIMEOUT_S)

    def answer(self, ns, stamp, x, v) -> bool:
        """Compute the answer to the state (x, v) stamped `ns` (`stamp`) into the outgoing
        messages; False where this controller does not answer it (it has ended the run).
        The direct backend's computed loop calls it as on_state does."""
        t = seconds(ns)
        if not self.accepts(t):
            return False
        self.last_ns = ns
        # compute_s times the control law alone, as the paper's computation time does;
        # filling the messages is the same ROS work for every controller.
        started = time.perf_counter()
        force = self.force_law(t, x, v)
        self.compute_s += time.perf_counter() - started
        self.fill_messages(stamp, t, force)
        self.steps += 1
        if self.step_delay:
            time.sleep(self.step_delay)
        return True

    def accepts(self, t):
        """Whether this controller answers a state at t (False: it has ended the run)."""
        return True

    def compiled_answer(self):
        """(the compiled twin of `answer`'s law and desired trajectory, its parameters)
        where the direct backend may compute this controller's steps compiled
        (vdp_plant/compiled_steps.py): the paper's laws, answering every state at once;
        None for the others."""
        if self.controller not in ANSWERS or self.step_delay or \
                type(self).accepts is not ControllerNode.accepts:
            return None
        gains = self.gains or Gains(0.0, 0.0)
        return compiled_answer(self.controller), (self.lam, self.mu, gains.kp, gains.kd)

    def run_stats(self):
        """More timings or counts of this controller's run, for the bag's metadata."""
        return {}

    def on_run_end(self, status):
        self.publish_stats(compute_s=self.compute_s, steps=self.steps, **self.run_stats())
        self.finish(0, f"run {status['state']}: {self.steps} steps, control law computed in "
                    f"{self.compute_s * 1e3:.1f} ms")

    def fill_messages(self, stamp, t, force):
        """Set the outgoing messages of the step at t.  The command goes last: when the
        plant sees the last command, everything else of that step is already out."""
        fill_trajectory_point(self.desired_msg, stamp, desired_trajectory(t, self.lam))
        command = self.command_msg
        copy_stamp(stamp, command._header._stamp)
        if type(force) is float:  # into its slot: the property checks a float's type and range
            command._wrench._force._x = force
        else:  # a plugin's int or numpy float: checked (or refused) by the property
            command.wrench.force.x = force


def trajectory_message():
    """A one-point JointTrajectory for joint x, as /vdp/desired and /vdp/reference carry."""
    point = JointTrajectoryPoint(positions=[0.0], velocities=[0.0], accelerations=[0.0])
    return message_type(DESIRED)(joint_names=['x'], points=[point])


def fill_trajectory_point(msg, stamp, values):
    """(x, x', x'') into a message from trajectory_message(), written in place: the field
    setters validate every new list (about 1 us each), an element write does not."""
    copy_stamp(stamp, msg._header._stamp)
    point = msg._points[0]  # the slots, as protocol.stamp_from_ns writes them
    point._positions[0], point._velocities[0], point._accelerations[0] = values


def declare_gains(node):
    """Declare the FB gain parameters on `node` and return the resolved (Kp, Kd)."""
    values = node.declare(GAINS)
    gains = one_of('gains', values['gains'], GAIN_SETS)
    kp = finite_number('kp', values['kp'])
    kd = finite_number('kd', values['kd'])
    q = values['q']
    if len(q) != 2:
        raise ParameterError(f'q: must be two numbers > 0 (the diagonal of Q), got {list(q)!r}')
    q = [finite_number('q', value, positive=True) for value in q]
    r = finite_number('r', values['r'], positive=True)
    node.gains = resolve_gains(gains, node.mu, kp, kd, q, r)
    node.get_logger().info(f'gains {gains}: Kp={node.gains.kp:.6g}, Kd={node.gains.kd:.6g}')
    return node.gains
