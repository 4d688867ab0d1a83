"""
Tests of the experiment families (issue 11): specs, seeded draws, the safe adapter's target.

The full tables are produced by ``alqg compare --families all`` (docs/comparison.md); here each
family contributes its first draw, shortened to 0.3 s, so that every family is held to the
targets without the cost of the whole table.
"""

import argparse
import dataclasses
import json

from alqg_ros.cli import compare as cmp
import pytest


FAMILIES = cmp.family_names()


def test_every_issue_11_family_ships():
    assert set(FAMILIES) >= {'asymmetric_motors', 'heavier_body', 'high_start',
                             'sensor_noise_levels', 'fast_variation', 'parameter_steps',
                             'reference_levels', 'control_periods'}


def test_draws_are_seeded_and_named_by_run():
    first = cmp.family_scenarios('asymmetric_motors')
    second = cmp.family_scenarios('asymmetric_motors')
    assert [s.name for s in first] == [f'asymmetric_motors_{i}' for i in range(len(first))]
    truths = [s.plant.truth.nominal for s in first]
    assert truths == [s.plant.truth.nominal for s in second]
    assert len(set(truths)) == len(truths)
    assert truths[0][1] != truths[0][2]  # the motors differ


def test_the_control_periods_family_runs_at_half_and_two_milliseconds():
    assert {s.dt for s in cmp.family_scenarios('control_periods')} == {0.0005, 0.002}


def test_an_unknown_family_is_refused(tmp_path, capsys):
    args = argparse.Namespace(experiments='every', adapters='none,oracle', out=str(tmp_path),
                              no_plots=True, families='no_such_family')
    assert cmp.run(args) == 2
    assert 'unknown family' in capsys.readouterr().err


@pytest.fixture(scope='module')
def first_draws():
    """Run the first draw of every family, 0.3 s, with none, the safe adapter and the oracle."""
    scenarios = [dataclasses.replace(cmp.family_scenarios(name)[0], duration=0.3)
                 for name in FAMILIES]
    return cmp.compare(scenarios, ('none', 'supervised', 'oracle'), keep_records=False)


@pytest.mark.parametrize('family', FAMILIES)
def test_the_safe_adapter_is_not_worse_than_no_adaptation(first_draws, family):
    runs = first_draws[f'{family}_0']
    none = runs['none']['metrics']['rms_tracking_error']
    assert runs[cmp.SAFE_ADAPTER]['metrics']['rms_tracking_error'] <= cmp.TARGET_VS_NONE * none


def test_families_command_writes_the_summary(tmp_path):
    args = argparse.Namespace(experiments='every', adapters='none,oracle', out=str(tmp_path),
                              no_plots=True, families='control_periods')
    assert cmp.run(args) == 0
    text = (tmp_path / 'families.md').read_text()
    assert '| control_periods | 4 |' in text
    data = json.loads((tmp_path / 'families.json').read_text())
    assert data['families']['control_periods'] == [f'control_periods_{i}' for i in range(4)]
    assert data['summary']['control_periods']['oracle']['worst_vs_oracle'] == 1.0
    assert data['draws']['control_periods_0']['config']['dt'] == 0.0005
