"""
A controller killed mid-run and started again takes over at the step the plant waits for.

The controllers are real processes started with ``ros2 run alqg_ros controller`` (skipped
without the ros2 command line); plant and reference run in the test's graph.
"""

import os
import signal
import time

from ros2cli_helpers import ros2_cli
from ros_helpers import plant_beside_reference, ros_graph


def test_killed_controller_is_replaced_without_a_missed_step():
    with ros_graph() as graph, ros2_cli(graph.domain_id) as cli:
        # a long watchdog: the old behaviour (wait for it, then 0 V) would show as a miss
        plant = plant_beside_reference(graph, {'duration': 0.0, 'lockstep_timeout': 30.0})
        first = cli.start(['run', 'alqg_ros', 'controller'])
        assert graph.spin_until(lambda: plant.plant.k >= 300, timeout=90.0), first.output()
        os.killpg(first.pid, signal.SIGKILL)
        assert first.wait(timeout=10.0) is not None
        resent = plant.counters['measurements_resent']
        replacement = cli.start(['run', 'alqg_ros', 'controller'])
        started = time.monotonic()
        # The step the plant waits for when it re-publishes its measurement to the replacement
        # (read then, not right after the kill: a command of the killed controller that was
        # still in flight may be applied late on a loaded machine and advance the plant by one)
        assert graph.spin_until(lambda: plant.counters['measurements_resent'] > resent,
                                timeout=90.0), replacement.output()
        stalled_at = plant.plant.k
        assert graph.spin_until(lambda: plant.plant.k >= stalled_at + 200, timeout=90.0), \
            replacement.output()
        took = time.monotonic() - started
        counters = dict(plant.counters)
        output = replacement.output()
    print(f'takeover: step {stalled_at}, {took:.2f} s after the replacement was started, '
          f'{counters["measurements_resent"]} re-publications')
    assert counters['commands_missed'] == 0
    assert counters['watchdog_trips'] == 0
    assert counters['measurements_resent'] >= 1
    assert f'initialised from the measurement at step {stalled_at} ' in output
