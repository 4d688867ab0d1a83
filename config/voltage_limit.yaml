# Issue 5: the paper's adapted experiment (section 2.3) with a 12 V motor driver limit and the
# integral action with conditional-integration anti-windup. At the truth, holding 2 rad/s needs
# u = k_f k_bw omega / k_g = 0.0522 * 20 pi * 2 / 0.5 = 13.1 V, so the high set-point is not
# reachable at 12 V (at most 1.83 rad/s): the run shows saturation and what windup would do.
version: 1
name: voltage_limit
description: 'Issue 5: section 2.3 start, 12 V limit, integral action with clamping anti-windup'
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
  theta0: [0.1, 6.283185307179586, 6.283185307179586]     # the start of section 2.3; 2*pi
  q: [50.0, 50.0, 1.0, 1.0]            # eq. 1.17
  r: [0.0001, 0.001]                   # eq. 1.18
  w: [0.0002, 0.0002, 0.0001, 0.0001]  # eq. 1.22
  process_noise: [1.0, 1.0, 1.0, 1.0]  # eq. 1.21
  voltage_limit: 12.0                  # V, |u_i| <= 12 (the motor driver)
  integral_action: true                # augmented LQR on the wheel-rate error integral
  anti_windup: clamp                   # conditional integration while saturated
adapter:                               # alqg compare runs it with none, paper, rls, oracle
  kind: paper                          # eq. 1.23
  gamma: [0.01, 0.01, 0.01]            # as sections 2.3 and 2.5
