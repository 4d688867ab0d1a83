"""
MJCF of the differential-drive robot, generated from the robot constants (section 1.2).

Bodies (all inertias explicit, so the model's masses are exactly the constants):

- ``chassis``: a free body whose frame sits at the middle of the wheel axle, mass ``m_b``, the
  inertia of a uniform disk of diameter ``d`` (eq. 1.6: ``m_b d^2 / 8`` about the vertical,
  half that about the horizontal axes), centre of mass on the axle;
- ``right_wheel`` and ``left_wheel`` at ``y = -d/2`` and ``+d/2``: hinges about ``y`` (the
  joint names of the graph), thin disks of mass ``m_w`` and radius ``r`` (eq. 1.7:
  ``m_w r^2 / 2`` about the axle, ``m_w r^2 / 4`` about a diameter), joint damping ``k_f``
  (eq. 1.2's viscous friction, set again every step when the truth varies), dry friction
  ``coulomb`` (``frictionloss``), collision shape a sphere of radius ``r`` (one contact under
  the axle, as a thin tyre has) with the floor's friction coefficient;
- two caster balls on the chassis, ``0.4 d`` ahead and behind the axle, touching the floor,
  frictionless (``condim = 1``) and massless, with contacts softer than the tyres'
  (``caster_timeconst``, sprung casters): they keep the chassis level and the drive wheels
  carry the weight (four rigid contacts under one rigid body share it in proportions set by
  the contact softness alone; with equally stiff contacts the casters would take 74 %).

The motors are ``motor`` actuators with gear 1 whose ``ctrl`` is the motor torque: the
first-order motor of eq. 1.8 is integrated exactly by the plant and its mean torque over each
physics step applied (:mod:`alqg_ros.plants.mujoco_plant`).
"""

from typing import Mapping

from alqg_ros.core.model import RobotConstants


#: Joint names (as on ``alqg/joint_states``).
WHEEL_JOINTS = ('right_wheel_joint', 'left_wheel_joint')
#: Standard gravity in m/s^2.
GRAVITY = 9.81


def robot_mjcf(constants: RobotConstants, options: Mapping[str, float], k_f: float,
               timestep: float) -> str:
    """
    Return the MJCF text of the robot on a flat floor.

    Parameters
    ----------
    constants : RobotConstants
        Masses and sizes (``m_b``, ``m_w``, ``d``, ``r``).
    options : mapping
        The ``mujoco`` plant options (:data:`alqg_ros.plants.mujoco_options.MUJOCO_OPTIONS`).
    k_f : float
        Initial joint damping (viscous friction) in N m s.
    timestep : float
        Physics timestep in s.

    Returns
    -------
    str
        The MJCF document.

    """
    m_b, m_w, d, r = constants.m_b, constants.m_w, constants.d, constants.r
    body_yaw = m_b * d ** 2 / 8.0
    body_tilt = body_yaw / 2.0
    wheel_axle = m_w * r ** 2 / 2.0
    wheel_diameter = m_w * r ** 2 / 4.0
    caster = float(options['caster_radius'])
    caster_x = 0.4 * d
    caster_z = caster - r
    caster_solref = f'solref="{float(options["caster_timeconst"])!r} 1"'
    friction = float(options['friction'])
    coulomb = float(options['coulomb'])
    noslip = int(options['noslip_iterations'])
    # the dry-friction constraint as stiff as the tyres (MuJoCo's default lets it creep)
    joint_timeconst = float(options['contact_timeconst'])
    solref = f'solref="{float(options["contact_timeconst"])!r} 1"'

    def wheel(name: str, side: float) -> str:
        return f"""
    <body name="{name}" pos="0 {side * d / 2.0!r} 0">
      <joint name="{name}_joint" type="hinge" axis="0 1 0" damping="{k_f!r}"
             frictionloss="{coulomb!r}" solreffriction="{joint_timeconst!r} 1"/>
      <inertial pos="0 0 0" mass="{m_w!r}"
                diaginertia="{wheel_diameter!r} {wheel_axle!r} {wheel_diameter!r}"/>
      <geom name="{name}_tyre" type="sphere" size="{r!r}" condim="3"
            friction="{friction!r} 0 0" priority="1" {solref}/>
    </body>"""

    return f"""<mujoco model="alqg_diff_drive">
  <option timestep="{timestep!r}" gravity="0 0 {-GRAVITY!r}" integrator="Euler"
          cone="elliptic" noslip_iterations="{noslip}"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="{friction!r} 0 0" condim="3"/>
    <body name="chassis" pos="0 0 {r!r}">
      <freejoint name="chassis_free"/>
      <inertial pos="0 0 0" mass="{m_b!r}"
                diaginertia="{body_tilt!r} {body_tilt!r} {body_yaw!r}"/>
      <geom name="front_caster" type="sphere" size="{caster!r}" mass="0"
            pos="{caster_x!r} 0 {caster_z!r}" condim="1" priority="1" {caster_solref}/>
      <geom name="rear_caster" type="sphere" size="{caster!r}" mass="0"
            pos="{-caster_x!r} 0 {caster_z!r}" condim="1" priority="1" {caster_solref}/>
      {wheel('right_wheel', -1.0)}
      {wheel('left_wheel', 1.0)}
    </body>
  </worldbody>
  <actuator>
    <motor name="right_motor" joint="{WHEEL_JOINTS[0]}" gear="1"/>
    <motor name="left_motor" joint="{WHEEL_JOINTS[1]}" gear="1"/>
  </actuator>
</mujoco>
"""
