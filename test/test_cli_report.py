"""``alqg report``: the offline runner's outputs, computed from bags through the same code."""

import json
import math
from pathlib import Path

from alqg_ros.bag.reader import required_topics
from alqg_ros.cli.main import main
from alqg_ros.cli.report import write_report
from alqg_ros.core.metrics import compute_metrics
from alqg_ros.experiments.outputs import write_outputs
from test_bag_reader import offline_record, write_graph_bag


def same(a, b):
    """Compare metric dicts, NaN equal to NaN."""
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), key
        else:
            assert x == y, key


def test_report_of_two_bags_equals_offline_outputs(tmp_path):
    """Metrics, metrics.json and the comparison table match the offline runner's."""
    records = {'known': offline_record('known', 0.25), 'uncertain': offline_record()}
    bags = [write_graph_bag(tmp_path / 'bags', rec, name=name) for name, rec in records.items()]
    result = write_report(bags, str(tmp_path / 'report'), plots=False)
    assert list(result['metrics']) == ['known', 'uncertain']
    for name, rec in records.items():
        same(result['metrics'][name], compute_metrics(rec))
    offline = write_outputs(records, tmp_path / 'offline', plots=False)
    assert result['table'] == offline.table
    from_bags = json.loads((tmp_path / 'report' / 'metrics.json').read_text())
    from_sim = json.loads((tmp_path / 'offline' / 'metrics.json').read_text())
    assert from_bags == from_sim
    md = (tmp_path / 'report' / 'metrics.md').read_text()
    assert 'known' in md and 'uncertain' in md
    provenance = json.loads((tmp_path / 'report' / 'report.json').read_text())['bags']
    assert sorted(provenance) == ['known', 'uncertain']


def test_cli_writes_figures_and_refuses_incomplete_bags(tmp_path, capsys):
    """``alqg report`` writes the figures; a bag lacking topics exits 2 naming them."""
    record = offline_record('known', 0.1)
    good = write_graph_bag(tmp_path, record, name='good')
    assert main(['report', good, '--out', str(tmp_path / 'out')]) == 0
    assert list((tmp_path / 'out').rglob('*.png'))
    topics = required_topics()
    bad = write_graph_bag(tmp_path, record, name='bad', skip=(topics['theta_true'],))
    assert main(['report', good, bad, '--out', str(tmp_path / 'out2')]) == 2
    err = capsys.readouterr().err
    assert topics['theta_true'] in err and 'lacks topics' in err


def test_report_refuses_a_truncated_bag_unless_asked_to_recover(tmp_path, capsys):
    """A killed recording (no summary, no metadata.yaml) is refused; --recover reports it."""
    record = offline_record('known', 0.2)
    bag = Path(write_graph_bag(tmp_path, record, name='cut'))
    mcap_file = bag / 'cut_0.mcap'
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:int(len(data) * 0.9)])
    (bag / 'metadata.yaml').unlink()
    assert main(['report', str(bag), '--out', str(tmp_path / 'no'), '--no-plots']) == 2
    assert 'recover' in capsys.readouterr().err
    assert main(['report', str(bag), '--recover', '--out', str(tmp_path / 'yes'),
                 '--no-plots']) == 0
    assert (bag / 'metadata.yaml').exists() and (bag / 'cut_0.mcap.truncated').exists()
    metrics = json.loads((tmp_path / 'yes' / 'metrics.json').read_text())
    assert list(metrics) == ['cut']
