# Paper section 2.3, figures 2.5-2.6: "System Performance, Adapted Parameters". The truth is
# nominal; the model starts wrong (k_f = 0.1, k_bw_r = k_bw_l = 2 pi) and is adapted by
# eq. 1.23 with gamma_p = 0.01 for every parameter.
version: 1
name: adapted
description: 'Section 2.3: wrong initial model (k_f 0.1, k_bw 2 pi), paper adapter gamma 0.01'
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
  x0: [2.1, 1.5, 0.0, 0.0]
  variation:
    kind: constant
controller:
  theta0: [0.1, 6.283185307179586, 6.283185307179586]     # section 2.3; 2*pi
  q: [50.0, 50.0, 1.0, 1.0]            # eq. 1.17
  r: [0.0001, 0.001]                   # eq. 1.18
  w: [0.0002, 0.0002, 0.0001, 0.0001]  # eq. 1.22
  process_noise: [1.0, 1.0, 1.0, 1.0]  # eq. 1.21
adapter:
  kind: paper                          # eq. 1.23
  gamma: [0.01, 0.01, 0.01]            # section 2.3
