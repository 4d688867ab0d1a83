"""``/clock`` as ROS time sources and simulators use it: best-effort clocks, no replayed time."""

import re

from alqg_ros.core.timebase import step_from_stamp_ns, step_stamp_ns
from alqg_ros.ros import conversions
from alqg_ros.ros.node_common import subscriber_nodes
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.qos import clock_qos, data_qos, latched_qos, qos, topic
from alqg_ros.ros.reference_node import ReferenceNode
import pytest
import rclpy.node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros2cli_helpers import ros2_cli
from ros_helpers import overrides, ros_graph


DT = 0.001
#: What gazebo and rclcpp's ClockQoS publish: best effort, volatile, keep_last 1.
SIMULATOR_CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)


class SetpointProbe(rclpy.node.Node):
    """Publishes ``/clock`` with a chosen QoS and collects the reference's set-points."""

    def __init__(self, clock_profile: QoSProfile, **kwargs):
        """Create the clock publisher and the set-point subscription."""
        super().__init__('clock_probe', **kwargs)
        self.clock = self.create_publisher(conversions.Clock, topic('clock'), clock_profile)
        self.received = []
        self.subscription = self.create_subscription(
            conversions.JointState, topic('reference'), self.received.append, latched_qos())

    def steps(self):
        """Return the steps of the received set-points, in arrival order."""
        return [step_from_stamp_ns(conversions.ns_from_stamp(m.header.stamp), DT)
                for m in self.received]

    def tick(self, k):
        """Publish ``/clock(t_k)``."""
        self.clock.publish(conversions.clock_message(step_stamp_ns(k, DT)))


@pytest.fixture
def graph():
    with ros_graph() as g:
        yield g


def _reference_graph(graph, clock_profile):
    probe = graph.add(SetpointProbe(clock_profile, context=graph.context))
    reference = graph.add(ReferenceNode(context=graph.context,
                                        parameter_overrides=overrides({'lookahead': 3})))
    assert graph.spin_until(lambda: probe.subscription.get_publisher_count() >= 1
                            and probe.clock.get_subscription_count() >= 1)
    return probe, reference


def _tick_until(graph, probe, k, condition):
    """Publish t_k again on every spin until ``condition`` (a repeated tick is handled once)."""
    def published_and_met():
        probe.tick(k)
        return condition()
    return graph.spin_until(published_and_met, 10.0)


def test_a_simulators_best_effort_clock_drives_the_reference(graph):
    probe, reference = _reference_graph(graph, SIMULATOR_CLOCK)
    assert graph.spin_until(lambda: len(probe.received) == 4)  # r_0 .. r_3 before any tick
    assert _tick_until(graph, probe, 3, lambda: len(probe.received) == 7)
    assert _tick_until(graph, probe, 6, lambda: len(probe.received) == 10)
    graph.spin_for_steps(20)
    assert probe.steps() == list(range(10))
    assert reference.counters['clock_gaps'] == 0


def test_first_setpoints_go_out_before_the_first_tick(graph):
    probe, reference = _reference_graph(graph, qos('clock'))
    assert graph.spin_until(lambda: len(probe.received) == 4)
    graph.spin_for_steps(20)
    assert probe.steps() == [0, 1, 2, 3]
    # the first tick continues from there; a tick on both subscriptions is handled once
    probe.tick(0)
    probe.tick(3)
    assert graph.spin_until(lambda: len(probe.received) == 7)
    graph.spin_for_steps(20)
    assert probe.steps() == list(range(7))
    assert reference.counters['clock_gaps'] == 0


def test_a_reference_joining_a_running_clock_starts_at_its_step(graph):
    probe, reference = _reference_graph(graph, qos('clock'))
    assert graph.spin_until(lambda: len(probe.received) == 4)
    probe.tick(500)
    assert graph.spin_until(lambda: len(probe.received) == 8)
    assert probe.steps()[4:] == [500, 501, 502, 503]
    assert reference.counters['clock_gaps'] == 0


def test_subscriber_nodes_counts_a_node_with_two_subscriptions_once(graph):
    publisher_node = graph.add(rclpy.node.Node('clock_source', context=graph.context))
    publisher = publisher_node.create_publisher(conversions.Clock, topic('clock'), qos('clock'))
    reader = graph.add(rclpy.node.Node('two_subscriptions', context=graph.context))
    reader.create_subscription(conversions.Clock, topic('clock'), lambda m: None, clock_qos())
    reader.create_subscription(conversions.Clock, topic('clock'), lambda m: None, data_qos())
    assert graph.spin_until(lambda: publisher.get_subscription_count() == 2
                            and subscriber_nodes(publisher_node, publisher) == 1)
    other = graph.add(rclpy.node.Node('one_subscription', context=graph.context))
    other.create_subscription(conversions.Clock, topic('clock'), lambda m: None, clock_qos())
    assert graph.spin_until(lambda: subscriber_nodes(publisher_node, publisher) == 2)
    assert publisher.get_subscription_count() == 3


class Responder(rclpy.node.Node):
    """Answers every measurement with 0 V, so a lockstep plant keeps stepping."""

    def __init__(self, **kwargs):
        """Subscribe to the measurements, publish commands."""
        super().__init__('responder', **kwargs)
        self.command = self.create_publisher(conversions.Float64MultiArray, topic('command'),
                                             qos('command'))
        self.create_subscription(conversions.JointState, topic('joint_states'), self.answer,
                                 qos('joint_states'))

    def answer(self, _msg):
        """Send the command of the step just measured."""
        self.command.publish(conversions.array_message([0.0, 0.0]))


def test_ros2_topic_echo_clock_prints_the_current_time_not_an_old_tick(graph):
    with ros2_cli(graph.domain_id) as cli:
        graph.add(Responder(context=graph.context))
        plant = graph.add(PlantNode(context=graph.context, parameter_overrides=overrides(
            {'duration': 0.0, 'lockstep_timeout': 5.0})))
        assert graph.spin_until(lambda: plant.started and plant.counters['commands_applied']
                                >= 300, 30.0)
        first_possible = plant.counters['commands_applied']
        # The type is given, as users do in scripts: without it echo gives up when discovery
        # has not yet shown it the publisher ('does not appear to be published yet').
        echo = cli.start(['topic', 'echo', '/clock', 'rosgraph_msgs/msg/Clock', '--once'])
        assert graph.spin_until(lambda: 'nanosec' in echo.output(), 60.0), echo.output()
        seconds = re.search(r'sec: (\d+)\s+nanosec: (\d+)', echo.output())
        assert seconds, echo.output()
        printed_ns = int(seconds.group(1)) * 10**9 + int(seconds.group(2))
        assert printed_ns >= step_stamp_ns(first_possible - 10, DT), echo.output()


class HaltingResponder(Responder):
    """Answers the measurements of steps 0 .. ``last`` only, so the plant then waits."""

    def __init__(self, last, **kwargs):
        """Answer up to step ``last``."""
        super().__init__(**kwargs)
        self.last = last

    def answer(self, msg):
        """Send the command unless the step is past ``last``."""
        if step_from_stamp_ns(conversions.ns_from_stamp(msg.header.stamp), DT) <= self.last:
            super().answer(msg)


def test_a_clock_reader_matched_after_the_last_tick_gets_it_while_the_step_waits(graph):
    """A reference whose match completes late must not leave the lockstep run without r_k+1."""
    graph.add(HaltingResponder(10, context=graph.context))
    plant = graph.add(PlantNode(context=graph.context, parameter_overrides=overrides(
        {'duration': 0.0, 'lockstep_timeout': 60.0})))
    assert graph.spin_until(lambda: plant.counters['commands_applied'] == 11, 30.0)
    ticks = []
    late = graph.add(rclpy.node.Node('late_clock_reader', context=graph.context))
    late.create_subscription(conversions.Clock, topic('clock'), ticks.append, data_qos())
    assert graph.spin_until(lambda: ticks, 30.0)
    assert conversions.ns_from_stamp(ticks[0].clock) == step_stamp_ns(10, DT)
    assert plant.counters['clock_resent'] >= 1 and plant.counters['commands_applied'] == 11
