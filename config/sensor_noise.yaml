# Issue 5: the paper's adapted experiment (section 2.3) with sensor noise at the covariances the
# Kalman filter assumes (eq. 1.22): std = sqrt(diag W) = [0.0141, 0.0141, 0.01, 0.01].
version: 1
name: sensor_noise
description: 'Issue 5: section 2.3 start with sensor noise std = sqrt(diag W) of eq. 1.22'
duration: 1.0                # s (chapter 2: "run for 1 second")
dt: 0.001                    # s (chapter 2: "base time step of 0.001 seconds")
reference:                   # chapter 2: "a 4 Hz square wave"; levels are this package's choice
  kind: square_wave          # (docs/scenarios.md): 2.0 / 1.0 rad/s bracket the initial rates
  frequency: 4.0             # Hz
  high: [2.0, 2.0]           # rad/s [right, left]
  low: [1.0, 1.0]            # rad/s
  start_high: true
noise:                       # eq. 1.22: W = diag(2e-4, 2e-4, 1e-4, 1e-4); std = sqrt(W)
  sensor_std: [0.01414213562373095, 0.01414213562373095, 0.01, 0.01]
  process_std: [0.0, 0.0, 0.0, 0.0]
  seed: 1
truth:
  theta: [0.0522, 62.83185307179586, 62.83185307179586]   # [k_f, k_bw_r, k_bw_l]; 20*pi
  x0: [2.1, 1.5, 0.0, 0.0]
  variation:
    kind: constant
controller:
  theta0: [0.1, 6.283185307179586, 6.283185307179586]     # the start of section 2.3; 2*pi
  q: [50.0, 50.0, 1.0, 1.0]            # eq. 1.17
  r: [0.0001, 0.001]                   # eq. 1.18
  w: [0.0002, 0.0002, 0.0001, 0.0001]  # eq. 1.22
  process_noise: [1.0, 1.0, 1.0, 1.0]  # eq. 1.21
adapter:                               # alqg compare runs it with none, paper, rls, oracle
  kind: paper                          # eq. 1.23
  gamma: [0.01, 0.01, 0.01]            # as sections 2.3 and 2.5
