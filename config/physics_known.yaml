# Issue 10: the 'known' experiment (config/known.yaml, unchanged otherwise) on the MuJoCo rigid-
# body plant with wheel-floor friction 1.0, in the configuration that is safe on a real floor:
# the driver's torque limit derived from traction and the rigid_body design model. `alqg compare
# --plant model` runs the same file on the model plant.
version: 1
name: physics_known
description: 'Section 2.1: known parameters, model = truth, no adaptation on the MuJoCo plant (friction 1.0, safe)'
duration: 1.0                # s (chapter 2: "run for 1 second")
dt: 0.001                    # s (chapter 2: "base time step of 0.001 seconds")
reference:                   # chapter 2: "a 4 Hz square wave"; levels are this package's choice
  kind: square_wave          # (docs/scenarios.md): 2.0 / 1.0 rad/s bracket the initial rates
  frequency: 4.0             # Hz
  high: [2.0, 2.0]           # rad/s [right, left]
  low: [1.0, 1.0]            # rad/s
  start_high: true
noise:                       # the paper's runs are noise free (ode45 on the model)
  sensor_std: [0.0, 0.0, 0.0, 0.0]
  process_std: [0.0, 0.0, 0.0, 0.0]
  seed: 0
truth:
  theta: [0.0522, 62.83185307179586, 62.83185307179586]   # [k_f, k_bw_r, k_bw_l]; 20*pi
  x0: [2.1, 1.5, 0.0, 0.0]   # chapter 2: omega_r = 2.1, omega_l = 1.5 rad/s, zero torques
  variation:
    kind: constant
plant:                       # docs/physics.md: the robot as rigid bodies in MuJoCo
  kind: mujoco
  friction: 1.0                # rubber on a dry floor (Coulomb coefficient)
  effects:
    # A current-limited motor driver: half the traction of one wheel, mu N r = 1.0 * 12.35 N
    # * 0.05 m = 0.62 N m (N: the wheel's share of the weight at rest), so that load transfer
    # and the wheel's own inertia leave a margin (docs/physics.md, "A safe configuration").
    torque_limit: 0.3          # N m
controller:
  design_model: rigid_body          # the exact Lagrangian of the bodies (docs/physics.md)
  theta0: [0.0522, 62.83185307179586, 62.83185307179586]  # model = truth; 20*pi
  q: [50.0, 50.0, 1.0, 1.0]            # eq. 1.17 (diagonal)
  r: [0.0001, 0.001]                   # eq. 1.18 (diagonal)
  w: [0.0002, 0.0002, 0.0001, 0.0001]  # eq. 1.22 (diagonal)
  process_noise: [1.0, 1.0, 1.0, 1.0]  # F V F^T with F = V = I (eq. 1.21)
adapter:
  kind: none
