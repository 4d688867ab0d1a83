"""
Plant kinds outside the numerical core: importing this package registers them.

``mujoco`` (:mod:`alqg_ros.plants.mujoco_plant`): the robot as rigid bodies in MuJoCo, built
by :mod:`alqg_ros.plants.mjcf` from the robot constants. The engine is imported only when a
``mujoco`` plant is built, so scenario files are checked without it.
"""

from alqg_ros.core.plant import PlantConfig
from alqg_ros.core.plant_interface import PlantInterface
from alqg_ros.core.plant_kinds import PlantKind, register_plant_kind
from alqg_ros.plants.mujoco_options import MUJOCO_OPTIONS


def _make_mujoco_plant(config: PlantConfig) -> PlantInterface:
    """Import the engine and build the plant (only when a mujoco plant is asked for)."""
    from alqg_ros.plants.mujoco_plant import MujocoPlant
    return MujocoPlant(config)


register_plant_kind(PlantKind(
    'mujoco', _make_mujoco_plant, MUJOCO_OPTIONS,
    'rigid bodies in MuJoCo: wheels rolling on a floor with friction, two caster balls'))
