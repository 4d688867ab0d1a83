# Issue 5: the time-varying truth of section 2.4 at a slower 0.5 Hz (amplitude = nominal, as in
# the paper), model known at the start. The run lasts one whole period (2 s) so that it passes
# through the trough where every parameter is zero, as the 2 Hz run does twice.
version: 1
name: slow_variation
description: 'Issue 5: 0.5 Hz sine variation of every parameter, nominal initial model'
duration: 2.0                # s: one whole 0.5 Hz period (1 s would see only its upper half)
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
  x0: [2.1, 1.5, 0.0, 0.0]
  variation:
    kind: sine
    amplitude: 1.0           # multiple of nominal, as section 2.4
    frequency: 0.5           # Hz
    phase: 0.0               # rad
controller:
  theta0: [0.0522, 62.83185307179586, 62.83185307179586]  # known at the start; 20*pi
  q: [50.0, 50.0, 1.0, 1.0]            # eq. 1.17
  r: [0.0001, 0.001]                   # eq. 1.18
  w: [0.0002, 0.0002, 0.0001, 0.0001]  # eq. 1.22
  process_noise: [1.0, 1.0, 1.0, 1.0]  # eq. 1.21
adapter:                               # alqg compare runs it with none, paper, rls, oracle
  kind: paper                          # eq. 1.23
  gamma: [0.01, 0.01, 0.01]            # as sections 2.3 and 2.5
