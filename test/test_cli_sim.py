"""Tests of ``alqg sim`` (alqg_ros.cli.sim) and the outputs it writes."""

import json

from alqg_ros.cli.main import main
from alqg_ros.core.metrics import ADAPTATION_DEFINITIONS, compute_metrics, METRIC_DEFINITIONS
from alqg_ros.core.run_record import SERIES_WIDTHS
from alqg_ros.experiments import paths
from alqg_ros.experiments.outputs import read_series_npz, write_outputs
from alqg_ros.experiments.scenario_file import load_scenario, scenario_to_dict
import numpy as np
import pytest


@pytest.fixture()
def short_scenario(tmp_path):
    """Write a 0.3 s copy of the adapted experiment (two square-wave edges) as YAML."""
    import yaml
    data = scenario_to_dict(load_scenario('adapted'))
    data['name'] = 'adapted_short'
    data['duration'] = 0.3
    path = tmp_path / 'adapted_short.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    return path


def test_sim_writes_every_file_and_prints_the_table(tmp_path, short_scenario, capsys):
    out = tmp_path / 'out'
    code = main(['sim', '--scenario', f'known,{short_scenario}', '--out', str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert '| metric | units | known | adapted_short |' in printed
    for name in ('known', 'adapted_short'):
        for filename in paths.SCENARIO_FILES:
            path = out / name / filename
            assert path.is_file() and path.stat().st_size > 0, path
        assert (out / name / paths.STATE_PNG).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    metrics = json.loads((out / paths.METRICS_JSON).read_text())
    assert list(metrics) == ['known', 'adapted_short']
    markdown = (out / paths.METRICS_MD).read_text()
    for name, definition in METRIC_DEFINITIONS.items():
        assert f'| {name} |' in markdown
        assert definition.definition in markdown
    # The files hold the run: metrics recomputed from series.npz agree with metrics.json.
    record = read_series_npz(out / 'adapted_short' / paths.SERIES_NPZ)
    assert record.n_steps == 300
    assert record.meta['config']['duration'] == 0.3
    recomputed = compute_metrics(record)
    for key, value in recomputed.items():
        assert metrics['adapted_short'][key] == pytest.approx(value, rel=1e-12, nan_ok=True), key
    # ... and the adaptation summary stands beside them (issue 11)
    assert set(ADAPTATION_DEFINITIONS) <= set(metrics['adapted_short'])
    meta = json.loads((out / 'adapted_short' / paths.META_JSON).read_text())
    assert meta['scenario'] == 'adapted_short' and meta['adapter'] == 'paper'


def test_series_csv_holds_every_sample_exactly(tmp_path, short_scenario):
    out = tmp_path / 'out'
    assert main(['sim', '--scenario', str(short_scenario), '--out', str(out),
                 '--no-plots']) == 0
    record = read_series_npz(out / 'adapted_short' / paths.SERIES_NPZ)
    table = np.genfromtxt(out / 'adapted_short' / paths.SERIES_CSV, delimiter=',',
                          names=True)
    assert table.shape == (300,)
    np.testing.assert_array_equal(table['k'], np.arange(300))
    np.testing.assert_array_equal(table['t'], record.t)
    np.testing.assert_array_equal(table['u_r'], record.u[:, 0])
    np.testing.assert_array_equal(table['theta_hat_k_f'], record.theta_hat[:, 0])
    np.testing.assert_array_equal(table['x_true_tau_l'], record.x_true[:, 3])
    assert len(table.dtype.names) == 2 + sum(SERIES_WIDTHS.values())


def test_no_plots_writes_no_figures(tmp_path):
    out = tmp_path / 'out'
    assert main(['sim', '--scenario', 'known', '--out', str(out), '--no-plots']) == 0
    assert (out / 'known' / paths.SERIES_CSV).is_file()
    assert not list((out / 'known').glob('*.png'))


def test_unknown_scenario_fails_with_a_message(tmp_path, capsys):
    code = main(['sim', '--scenario', 'no_such_run', '--out', str(tmp_path / 'out')])
    assert code == 2
    assert "no scenario named 'no_such_run'" in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_invalid_file_fails_naming_the_key(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('version: 1\ntruth: {theta: [0.05, 1.0]}\n', encoding='utf-8')
    assert main(['sim', '--scenario', str(bad), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert 'bad.yaml' in err and 'truth.theta' in err


def test_write_outputs_refuses_unsafe_names_and_non_records(tmp_path):
    from alqg_ros.core.errors import InputTypeError, ScenarioError
    record = read_series_npz_from_run(tmp_path)
    with pytest.raises(ScenarioError, match='scenario name'):
        write_outputs({'../escape': record}, tmp_path / 'out', plots=False)
    with pytest.raises(InputTypeError, match='RunRecord'):
        write_outputs({'x': 'not a record'}, tmp_path / 'out', plots=False)


def read_series_npz_from_run(tmp_path):
    """Run the known experiment without plots and read its record back."""
    out = tmp_path / 'seed'
    assert main(['sim', '--scenario', 'known', '--out', str(out), '--no-plots']) == 0
    return read_series_npz(out / 'known' / paths.SERIES_NPZ)


def test_forced_progress_bar_runs_and_reports_on_stderr(tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['sim', '--scenario', 'known', '--out', str(out), '--no-plots',
                 '--progress', 'always']) == 0
    err = capsys.readouterr().err
    assert 'known' in err and 'step' in err
