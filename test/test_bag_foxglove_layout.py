"""config/foxglove_layout.json plots message paths that exist in a recorded bag."""

import json
from pathlib import Path
import re

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
from test_bag_reader import offline_record, write_graph_bag


LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'foxglove_layout.json'
SCRIPT_TOPIC = '/studio_script/estimation_error'


def resolve(message, field_path):
    """Follow ``a.b[2].c`` into a decoded message; raise if a step does not exist."""
    value = message
    for part in field_path.split('.'):
        match = re.fullmatch(r'(\w+)(?:\[(\d+)\])?', part)
        assert match, part
        value = getattr(value, match.group(1))
        if match.group(2) is not None:
            value = value[int(match.group(2))]
    return value


def test_layout_paths_resolve_in_a_recorded_bag(tmp_path):
    """Every plotted path names a recorded topic and a numeric field of its messages."""
    layout = json.loads(LAYOUT.read_text())
    panels = layout['configById']
    wanted = {'wheel rates', 'torques', 'estimation error', 'parameter'}
    titles = ' '.join(p.get('title', '') for p in panels.values()).lower()
    assert all(word in titles for word in wanted), titles
    bag = write_graph_bag(tmp_path, offline_record('uncertain', 0.05))
    first = {}
    with open(next(Path(bag).glob('*.mcap')), 'rb') as stream:
        for _, channel, _, decoded in make_reader(
                stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            first.setdefault(channel.topic, decoded)
    script = layout['userNodes']['alqg-estimation-error']['sourceCode']
    inputs = json.loads(re.search(r'inputs = (\[[^\]]*\])', script).group(1))
    assert set(inputs) <= set(first)
    assert f'output = "{SCRIPT_TOPIC}"' in script
    # the odometry topics (issue 10) come from the plant node, not from this offline bag
    from alqg_ros.ros.odometry_conversions import odometry_message
    odometry = odometry_message(0, np.zeros(3), np.zeros(2))
    first.setdefault('/alqg/odom', odometry)
    first.setdefault('/alqg/ground_truth/odom', odometry)
    path = panels['Plot!path']
    assert path['xAxisVal'] == 'custom'
    x_topic, _, x_field = path['xAxisPath']['value'].partition('.')
    assert isinstance(resolve(first[x_topic], x_field), float)
    count = 0
    for panel in panels.values():
        for series in panel.get('paths', []):
            topic, _, field_path = series['value'].partition('.')
            source = first[inputs[0]] if topic == SCRIPT_TOPIC else first[topic]
            assert isinstance(resolve(source, field_path), float), series['value']
            if series['timestampMethod'] == 'headerStamp':
                assert topic == SCRIPT_TOPIC or hasattr(first[topic], 'header'), topic
            count += 1
    assert count >= 20
