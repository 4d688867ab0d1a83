"""Evaluation outputs are built and published only while someone subscribes, and then fully."""

from alqg_ros.core.plant import Plant, PlantConfig
from alqg_ros.core.timebase import step_from_stamp_ns
from alqg_ros.ros import conversions
from alqg_ros.ros.node_common import publish_if_subscribed
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.qos import qos, topic
import pytest
from rclpy.node import Node
from ros_helpers import overrides, ros_graph


DT = 0.001


@pytest.fixture
def graph():
    with ros_graph() as g:
        yield g


def test_publish_if_subscribed_builds_nothing_without_a_subscriber(graph):
    node = graph.add(Node('lazy', context=graph.context))
    pub = node.create_publisher(conversions.Float64MultiArray, 'lazy/values', qos('command'))
    built = []

    def build():
        built.append(len(built))
        return conversions.array_message([float(len(built))])

    assert publish_if_subscribed(pub, build) is False
    assert built == []
    received = []
    node.create_subscription(conversions.Float64MultiArray, 'lazy/values', received.append,
                             qos('command'))
    assert graph.spin_until(lambda: pub.get_subscription_count() == 1)
    assert publish_if_subscribed(pub, build) is True
    assert graph.spin_until(lambda: len(received) == 1)
    assert list(received[0].data) == [1.0] and built == [0]


class CommandOnly(Node):
    """A stand-in controller: answers every measurement with 1 V and reads nothing else."""

    def __init__(self, **kwargs):
        """Create the two endpoints of the lockstep loop."""
        super().__init__('command_only', **kwargs)
        self.steps = []
        self.pub = self.create_publisher(conversions.Float64MultiArray, topic('command'),
                                         qos('command'))
        self.create_subscription(conversions.JointState, topic('joint_states'), self._on_y,
                                 qos('joint_states'))

    def _on_y(self, msg):
        """Answer the measurement."""
        self.steps.append(step_from_stamp_ns(conversions.ns_from_stamp(msg.header.stamp), DT))
        self.pub.publish(conversions.array_message([1.0, 1.0]))


def test_a_late_ground_truth_subscriber_gets_every_later_step_exactly(graph):
    loop = graph.add(CommandOnly(context=graph.context))
    plant = graph.add(PlantNode(context=graph.context, parameter_overrides=overrides(
        {'duration': 0.0, 'lockstep_timeout': 60.0})))  # 60 s: no miss from load
    assert graph.spin_until(lambda: len(loop.steps) >= 20)
    # nobody read the truth so far; a subscriber that joins now is matched and served
    late = graph.add(Node('late', context=graph.context))
    truth = []
    late.create_subscription(conversions.JointState, topic('ground_truth'), truth.append,
                             qos('ground_truth'))
    assert graph.spin_until(lambda: len(truth) >= 20)
    steps = [step_from_stamp_ns(conversions.ns_from_stamp(m.header.stamp), DT) for m in truth]
    assert steps[0] >= 20
    assert steps == list(range(steps[0], steps[0] + len(steps)))  # no gap once matched
    core = Plant(PlantConfig())
    for _ in range(steps[0]):
        core.step([1.0, 1.0])
    assert conversions.state_from_joint_state(truth[0])[1].tolist() == core.true_state.tolist()
    assert plant.counters['commands_missed'] == 0
