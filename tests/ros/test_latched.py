"""Latched messages (run info, status, stats) are taken on each node's watchdog as well as
by the executor (LoopNode.latched_subscription): a latched message comes once, and a run
that waits on the executor's event for it alone hangs when that event never comes.  Here
the event never comes by construction: the subscription is hidden from the executor."""

import tempfile

import rclpy
from numpy.testing import assert_array_equal
from rclpy.experimental import EventsExecutor
from std_msgs.msg import String

from helpers import wait_for
from vdp_bringup.analysis.records import read_run
from vdp_bringup.composed import graph
from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.domains import domain_lease
from vdp_bringup.launcher.executables import commands
from vdp_bringup.launcher.params_file import write_params_files
from vdp_controllers.laws import make_control_law
from vdp_plant.closed_loop import simulate
from vdp_plant.plant_node import PlantNode
from vdp_plant.protocol import LATCHED_QOS, LoopNode, json_message, run_nodes
from vdp_plant.timebase import time_grid
from vdp_plant.topics import RUN_INFO, RUN_STATUS


def hide_from_the_executor(node, topic):
    """The node's subscriptions to `topic`, removed from what an executor dispatches (rclpy
    keeps them in Node._subscriptions alone): no event of theirs is ever handled."""
    hidden = [s for s in node.subscriptions if s.topic_name == topic]
    for subscription in hidden:
        node._subscriptions.remove(subscription)
    return hidden


def test_a_status_whose_event_never_comes_is_taken_on_the_watchdog():
    with domain_lease() as domain:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            ended = []
            node = LoopNode('latched_test', context=context)
            node.watch_plant(ended.append)
            hidden = hide_from_the_executor(node, RUN_STATUS)
            assert len(hidden) == 1
            publisher = node.create_publisher(String, RUN_STATUS, LATCHED_QOS)
            publisher.publish(json_message({'state': 'finished', 'steps': 1}))
            executor = EventsExecutor(context=context)
            executor.add_node(node)

            def spun():
                executor.spin_once(timeout_sec=0.01)
                return bool(ended)
            wait_for(spun, 5)
            assert ended == [{'state': 'finished', 'steps': 1}]
            hidden[0].destroy()
            node.destroy_node()
            executor.shutdown()
        finally:
            rclpy.try_shutdown(context=context)


class PlantMissingItsRunInfoEvents(PlantNode):
    """The plant, its run info subscription hidden from the executor: the recorder's
    announcement reaches it through its watchdog alone."""

    def __init__(self, **node_options):
        super().__init__(**node_options)
        self.hidden = hide_from_the_executor(self, RUN_INFO)

    def destroy_node(self):
        for subscription in self.hidden:
            subscription.destroy()
        super().destroy_node()


def test_a_composed_run_starts_when_no_run_info_event_reaches_the_plant(tmp_path):
    config = RunConfig(bag=str(tmp_path / 'bag'), controller='ff', t_end=1.0, composed=True,
                       params={'plant': {'startup_timeout': 10.0}})
    (argv,) = commands(config, write_params_files(tempfile.mkdtemp(dir=tmp_path),
                                                  config)).values()
    recorder, controller, _ = graph(argv)
    with domain_lease() as domain:
        code = run_nodes([recorder, controller, PlantMissingItsRunInfoEvents], argv,
                         context=rclpy.Context(), cut_short=None, domain_id=domain)
    assert code == 0
    record = read_run(config.bag)
    assert record.status['state'] == 'finished'
    computed = simulate(make_control_law('ff', 5.0, 1.0), time_grid(0.01, 1.0), 1.0)
    for name in ('x', 'v', 'force'):
        assert_array_equal(getattr(record, name), getattr(computed, name), err_msg=name)
