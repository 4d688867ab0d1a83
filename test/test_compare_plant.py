"""``alqg compare --plant``: experiments moved to another plant kind, the plant ratio table."""

import dataclasses

from alqg_ros.cli.compare_plant import (plant_comparison, plant_comparison_markdown,
                                        with_plant_kind)
from alqg_ros.core.errors import AlqgError
from alqg_ros.experiments.scenario_file import load_scenario
import pytest


def test_with_plant_kind_moves_an_experiment_and_keeps_its_effects():
    physics = load_scenario('physics_voltage_limit')
    model = with_plant_kind(physics, 'model')
    assert model.plant.kind == 'model' and model.plant.options == ()
    assert model.plant.effects == physics.plant.effects
    assert with_plant_kind(physics, 'mujoco') is physics
    moved = with_plant_kind(load_scenario('known'), 'mujoco')
    assert moved.plant.kind == 'mujoco' and moved.plant.options_dict['friction'] == 1.0
    with pytest.raises(AlqgError, match='--plant'):
        with_plant_kind(physics, 'gazebo')


def test_plant_table_compares_each_run_with_the_model_plant():
    scenario = dataclasses.replace(load_scenario('physics_voltage_limit'), duration=0.3)
    result = plant_comparison([scenario], ['none'])
    row = result['physics_voltage_limit']['none']
    assert row['diverged'] == 0.0 and row['peak_voltage'] <= 12.0 + 1e-9
    assert row['ratio'] == pytest.approx(row['rms_physics'] / row['rms_model'])
    assert 0.7 < row['ratio'] < 1.3  # the safe configuration's target (issue 10)
    table = plant_comparison_markdown(result)
    assert '| physics_voltage_limit | none |' in table and 'rms_physics' in table
