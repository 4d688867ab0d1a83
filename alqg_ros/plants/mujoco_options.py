"""
Options of the ``mujoco`` plant kind: one table for scenario files and ROS parameters.

Pure Python (no MuJoCo import), so a scenario file is checked without loading the engine.
Every option is off or neutral by default where the paper has none (docs/physics.md gives the
source of each value).
"""

from typing import Tuple

from alqg_ros.core.plant_kinds import OptionSpec


#: The options of ``plant: {kind: mujoco, ...}`` (ROS parameters ``plant.<name>``).
MUJOCO_OPTIONS: Tuple[OptionSpec, ...] = (
    OptionSpec('friction', 1.0,
               'wheel-floor sliding friction coefficient (Coulomb, MuJoCo contact friction); '
               '1.0 is rubber on a dry floor, a large value (100) makes slip impossible',
               0.0, 1e6),
    OptionSpec('coulomb', 0.0,
               'dry (Coulomb) friction torque on each wheel joint in N m (MuJoCo '
               'frictionloss); 0: none, as in the paper', 0.0, 1e3),
    OptionSpec('stiction', 0.0,
               'breakaway torque of each wheel joint near rest in N m (applied instead of '
               'coulomb while |omega| < stiction_velocity); 0: same as coulomb', 0.0, 1e3),
    OptionSpec('stiction_velocity', 0.05,
               'wheel rate in rad/s below which the stiction torque applies', 0.0, 1e3,
               low_open=True),
    OptionSpec('substeps', 4,
               'physics steps per control period (timestep dt / substeps)', 1, 1000),
    OptionSpec('noslip_iterations', 0,
               'MuJoCo noslip solver iterations (removes the soft-contact creep; 0: off)',
               0, 1000),
    OptionSpec('contact_timeconst', 0.002,
               'time constant of the soft contacts in s (MuJoCo solref; >= 2 physics steps); '
               "MuJoCo's default 0.02 lets a loaded wheel creep 1.7 % against rolling",
               0.0, 1.0, low_open=True),
    OptionSpec('caster_radius', 0.02, 'radius of the two frictionless caster balls in m',
               0.0, 1.0, low_open=True),
    OptionSpec('caster_timeconst', 0.02,
               'time constant of the caster contacts in s (MuJoCo solref): sprung casters '
               'softer than the tyres, so the drive wheels carry the weight (12.35 of '
               '12.75 N each at rest with the defaults); the tyres use contact_timeconst',
               0.0, 1.0, low_open=True),
    OptionSpec('settle_time', 0.2,
               'simulated s the robot settles on its contacts (at rest) before step 0',
               0.0, 10.0),
)
