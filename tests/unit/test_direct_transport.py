"""vdp_plant.direct's transport, from its definition: delivery in publishing order, the
latched history a late subscriber gets, raw subscribers' bytes taken when published, a
message published again before it was delivered handed over as it was, timers only when
nothing is left to deliver."""

from std_msgs.msg import String

from vdp_plant.cdr import dds_sample
from vdp_plant.direct import DirectTransport
from vdp_plant.protocol import LATCHED_QOS, STEP_QOS, message_type, state_message, write_state


def test_messages_are_delivered_in_the_order_they_were_published_not_nested():
    transport, seen = DirectTransport(), []
    out = transport.publisher('/b', STEP_QOS)

    def on_a(msg):  # publishing from a callback queues: it never nests a delivery
        seen.append(('a', msg.data))
        out.publish(String(data=msg.data + '!'))
        seen.append(('a done', msg.data))
    transport.subscription('/a', on_a, STEP_QOS, raw=False)
    transport.subscription('/b', lambda msg: seen.append(('b', msg.data)), STEP_QOS, raw=False)
    a = transport.publisher('/a', STEP_QOS)
    a.publish(String(data='1'))
    a.publish(String(data='2'))
    assert transport.spin_until_done([]) == 0
    assert seen == [('a', '1'), ('a done', '1'), ('a', '2'), ('a done', '2'), ('b', '1!'),
                    ('b', '2!')]


def test_a_late_subscriber_gets_the_latched_history_and_a_raw_one_bytes():
    transport, seen = DirectTransport(), []
    info = transport.publisher('/vdp/run_info', LATCHED_QOS)
    for text in ('plant', 'controller'):
        info.publish(String(data=text))
    transport.subscription('/vdp/run_info', seen.append, LATCHED_QOS, raw=True)
    transport.subscription('/vdp/run_info', seen.append, STEP_QOS, raw=False)  # volatile
    transport.spin_until_done([])
    assert seen == [dds_sample(String(data=text), 'std_msgs/msg/String')
                    for text in ('plant', 'controller')]
    assert all(len(raw) % 4 == 0 for raw in seen)
    assert transport.publisher_counts['/vdp/run_info'] == 1


def test_a_message_written_in_place_reaches_each_reader_as_it_was_published():
    """A node writes its state message in place each step: a reader that gets step 0
    after step 1 was published sees step 0, as a DDS sample would show it."""
    transport, seen = DirectTransport(), []
    transport.subscription('/vdp/state', lambda m: seen.append(('obj', m.position[0])),
                           STEP_QOS, raw=False)
    transport.subscription('/vdp/state', lambda raw: seen.append(('raw', len(raw))),
                           STEP_QOS, raw=True)
    state = transport.publisher('/vdp/state', STEP_QOS)
    msg = state_message()
    state.publish(write_state(msg, 0, 1.0, 0.0))
    state.publish(write_state(msg, 10**7, 2.0, 0.0))
    transport.spin_until_done([])
    assert [s for s in seen if s[0] == 'obj'] == [('obj', 1.0), ('obj', 2.0)]
    assert msg.position[0] == 2.0


def test_timers_fire_only_when_nothing_is_left_to_deliver_in_the_order_they_are_due():
    transport, fired = DirectTransport(), []
    pub = transport.publisher('/x', STEP_QOS)

    class Node:  # a node is done once its second timer has fired twice
        exit_code = 0

        class done:  # noqa: N801 - rclpy's Future, as spin_until_done reads it
            @staticmethod
            def done():
                return fired.count('slow') == 2

        def close(self):
            fired.append('closed')
    transport.timer(0.25, lambda: fired.append('slow'))
    transport.timer(0.1, lambda: (fired.append('fast'), pub.publish(message_type('/clock')())))
    transport.subscription('/x', lambda m: fired.append('delivered'), STEP_QOS, raw=False)
    assert transport.spin_until_done([Node()]) == 0
    assert fired == ['fast', 'delivered', 'fast', 'delivered', 'slow', 'fast', 'delivered',
                     'fast', 'delivered', 'slow', 'closed']
