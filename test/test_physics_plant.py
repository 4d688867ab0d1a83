"""The MuJoCo plant kind, the rigid_body design model, the kind-independent effects (issue 10)."""

import dataclasses
import math

from alqg_ros.core.errors import ParameterError, ScenarioError
from alqg_ros.core.model import DEFAULT_CONSTANTS
from alqg_ros.core.odometry import DiffDriveOdometry
from alqg_ros.core.plant import Plant, PlantConfig
from alqg_ros.core.plant_effects import EffectPlant, EffectsConfig
from alqg_ros.core.plant_interface import PlantInterface
from alqg_ros.core.plant_kinds import make_plant
from alqg_ros.core.simulation import run_offline
from alqg_ros.experiments.scenario_file import (load_scenario, scenario_from_dict,
                                                scenario_to_dict)
import alqg_ros.plants  # noqa: F401 (registers the mujoco kind)
from alqg_ros.plants.mujoco_plant import MujocoPlant, SLIP_THRESHOLD
import numpy as np
import pytest
import yaml


REST = (0.0, 0.0, 0.0, 0.0)


def _mujoco(x0=REST, **options):
    return make_plant(PlantConfig(kind='mujoco', options=options, x0=x0))


def _voltage(k):
    """Open-loop test input: both wheels forward, then a turn, then reversing (V)."""
    return np.array([1.0, -0.5]) if (k // 125) % 2 == 0 else np.array([-0.3, 0.8])


def _wheel_rate_error(model_plant, physics_plant, steps=1000):
    """Max |omega_model - omega_physics| over the run, relative to max |omega|."""
    model, physics = [], []
    for k in range(steps):
        model.append(model_plant.step(_voltage(k))[:2])
        physics.append(physics_plant.step(_voltage(k))[:2])
    model, physics = np.array(model), np.array(physics)
    return float(np.max(np.abs(model - physics)) / np.max(np.abs(physics)))


def test_rigid_body_model_matches_mujoco_within_one_percent_and_the_paper_model_does_not():
    rigid = dataclasses.replace(DEFAULT_CONSTANTS, inertia_model='rigid_body')
    rigid_error = _wheel_rate_error(Plant(PlantConfig(constants=rigid, x0=REST)),
                                    _mujoco(friction=100.0))
    paper_error = _wheel_rate_error(Plant(PlantConfig(x0=REST)), _mujoco(friction=100.0))
    print(f'rigid_body {rigid_error:.4%}, paper {paper_error:.4%} of max |omega|')
    assert rigid_error < 0.01
    assert paper_error > 3.0 * rigid_error  # the left-out wheel masses are visible


def test_rigid_body_inertia_adds_the_wheels_mass_and_yaw_inertia():
    paper = DEFAULT_CONSTANTS
    rigid = dataclasses.replace(paper, inertia_model='rigid_body')
    m_w, r, d = paper.m_w, paper.r, paper.d
    added_mass = 2.0 * m_w * r ** 2 / 4.0
    added_yaw = 2.0 * (m_w * r ** 2 / 4.0 + m_w * d ** 2 / 4.0) * r ** 2 / d ** 2
    assert rigid.d1 - paper.d1 == pytest.approx(added_mass + added_yaw, rel=1e-12)
    assert rigid.d2 - paper.d2 == pytest.approx(added_mass - added_yaw, rel=1e-12)


def test_slip_appears_with_low_friction_and_high_torque_and_not_with_high_friction():
    slips = {}
    for friction in (0.2, 100.0):
        plant = _mujoco(friction=friction)
        for _ in range(200):
            plant.step([40.0, 40.0])  # 0.32 N m per wheel at steady state
        slips[friction] = (plant.max_slip, plant.counters()['slip_steps'])
    assert slips[0.2][0] > 0.05 and slips[0.2][1] > 100  # m/s: the wheels spin on the floor
    assert slips[100.0][0] < SLIP_THRESHOLD and slips[100.0][1] == 0


def test_the_model_and_mujoco_plants_satisfy_the_interface():
    for plant in (Plant(PlantConfig()), _mujoco(),
                  make_plant(PlantConfig(effects=EffectsConfig(delay_steps=1)))):
        assert isinstance(plant, PlantInterface)
    assert isinstance(_mujoco(), MujocoPlant)


def test_mujoco_plant_is_deterministic_and_starts_rolling_at_x0():
    first, second = _mujoco(x0=(2.1, 1.5, 0.0, 0.0)), _mujoco(x0=(2.1, 1.5, 0.0, 0.0))
    assert np.allclose(first.measure(), [2.1, 1.5, 0.0, 0.0], atol=1e-9)
    assert np.max(np.abs(first.slip())) < 1e-9
    for k in range(50):
        assert np.array_equal(first.step(_voltage(k)), second.step(_voltage(k)))
    assert np.array_equal(first.true_pose(), second.true_pose())


def test_bad_mujoco_parameters_are_refused_with_file_key_and_range(tmp_path):
    base = scenario_to_dict(load_scenario('known'))
    cases = [(('plant', 'friction'), -0.5, 'plant.friction', '[0, 1e+06]'),
             (('plant', 'substeps'), 0, 'plant.substeps', '>= 1'),
             (('constants', 'm_w'), 0.0, 'constants.m_w', '> 0'),
             (('constants', 'm_b'), 0.0, 'constants.m_b', '> 0')]
    for (section, key), value, where, allowed in cases:
        data = scenario_to_dict(load_scenario('known'))
        data['plant'] = {'kind': 'mujoco'}
        data[section][key] = value
        path = tmp_path / 'bad.yaml'
        path.write_text(yaml.safe_dump(data), encoding='utf-8')
        with pytest.raises(ScenarioError) as caught:
            load_scenario(str(path))
        text = str(caught.value)
        assert str(path) in text and where in text and allowed in text, text
    base['plant'] = {'kind': 'mujoco', 'contact_timeconst': 0.0001}  # < 2 physics steps
    with pytest.raises(ParameterError, match='contact_timeconst'):
        run_offline(scenario_from_dict(base))


def test_physics_scenario_round_trips_through_the_file_schema():
    scenario = load_scenario('physics_known')
    assert scenario.plant.kind == 'mujoco'
    again = scenario_from_dict(scenario_to_dict(scenario))
    assert again.plant == scenario.plant
    assert again.controller.design_model == scenario.controller.design_model == 'rigid_body'


def test_encoder_quantisation_gives_rates_of_whole_counts():
    counts, dt = 2048, 0.001
    plant = make_plant(PlantConfig(effects=EffectsConfig(encoder_counts=counts)))
    quantum = 2.0 * math.pi / counts / dt
    for _ in range(20):
        y = plant.measure()
        assert np.allclose(y[:2] / quantum, np.round(y[:2] / quantum), atol=1e-9)
        assert np.array_equal(y[2:], plant.true_state[2:])
        plant.step([1.0, 1.0])
    assert not np.array_equal(plant.measure()[:2], plant.true_state[:2])


def test_measurement_delay_returns_the_sample_of_earlier_steps():
    plain = Plant(PlantConfig())
    delayed = EffectPlant(Plant(PlantConfig()), EffectsConfig(delay_steps=3))
    truth = []
    for k in range(10):
        truth.append(plain.measure())
        expected = truth[max(0, k - 3)]
        assert np.array_equal(delayed.measure(), expected)
        plain.step(_voltage(k))
        delayed.step(_voltage(k))


@pytest.mark.parametrize('kind', ['model', 'mujoco'])
def test_torque_limit_keeps_the_motor_torque_inside_on_either_plant(kind):
    limit = 0.05
    plant = make_plant(PlantConfig(kind=kind, effects=EffectsConfig(torque_limit=limit)))
    for _ in range(100):
        x = plant.step([600.0, -600.0])
        assert np.all(np.abs(x[2:]) <= limit * (1.0 + 1e-9))
    assert plant.counters()['torque_limited_steps'] == 100
    assert np.max(np.abs(plant.true_state[2:])) == pytest.approx(limit, rel=1e-6)


def test_odometry_follows_a_straight_line_and_a_circle():
    odometry = DiffDriveOdometry(DEFAULT_CONSTANTS)
    for _ in range(100):
        odometry.update([0.01, 0.01])
    assert np.allclose(odometry.pose, [100 * 0.01 * DEFAULT_CONSTANTS.r, 0.0, 0.0])
    odometry.reset()
    # one wheel still, the other turning: a circle of radius d / 2 about the still wheel
    increment = 2.0 * math.pi * DEFAULT_CONSTANTS.d / DEFAULT_CONSTANTS.r / 400
    for _ in range(400):
        odometry.update([increment, 0.0])
    assert np.allclose(odometry.pose[:2], [0.0, 0.0], atol=1e-12)
    assert odometry.pose[2] == pytest.approx(2.0 * math.pi)


def test_true_pose_agrees_with_wheel_odometry_without_slip_and_not_with_slip():
    errors = {}
    for friction in (100.0, 0.2):
        plant = _mujoco(friction=friction)
        odometry = DiffDriveOdometry(DEFAULT_CONSTANTS)
        angles = plant.wheel_angles()
        for k in range(300):
            plant.step([60.0, 20.0])
            odometry.update(plant.wheel_angles() - angles)
            angles = plant.wheel_angles()
        distance = np.hypot(*odometry.pose[:2])
        errors[friction] = np.hypot(*(plant.true_pose()[:2] - odometry.pose[:2])) / distance
    assert errors[100.0] < 0.01 < 0.1 < errors[0.2]
    model = Plant(PlantConfig())
    model.step([1.0, 1.0])
    assert model.slip().tolist() == [0.0, 0.0] and model.true_pose()[0] > 0.0


def test_coulomb_friction_and_stiction_hold_a_wheel_below_their_torque():
    # 2 V settle at k_g u / k_bw = 0.016 N m of motor torque per wheel.
    def turned(**options):
        plant = _mujoco(friction=100.0, **options)
        for _ in range(300):
            plant.step([2.0, 2.0])
        return float(np.max(np.abs(plant.wheel_angles())))

    free = turned()
    assert free > 0.05                                   # rad: the wheels turn freely
    # MuJoCo's dry friction is a soft constraint: a held wheel creeps ~7 mrad while the
    # motor torque builds up, then stops
    held = turned(coulomb=0.03)
    assert held < 0.2 * free                             # dry friction above the torque holds
    assert turned(coulomb=0.1) == pytest.approx(held, rel=0.05)  # held: the creep only
    assert turned(coulomb=0.005) > 0.5 * free            # below it the wheels turn
    assert turned(coulomb=0.005, stiction=0.03) < 0.2 * free  # breakaway above: held


def test_a_diverging_mujoco_run_raises_and_leaves_no_log_file(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    plant = _mujoco(friction=1.0)
    with pytest.raises(ParameterError, match='diverged'):
        for _ in range(2000):
            plant.step([1e7, -1e7])  # far above traction: the wheels spin up without bound
    assert not (tmp_path / 'MUJOCO_LOG.TXT').exists()
    assert any('MuJoCo:' in record.getMessage() for record in caplog.records)
