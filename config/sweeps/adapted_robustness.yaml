# Issue 12: robustness of the paper's adapted experiment (section 2.3). The true k_f, k_bw_r and
# k_bw_l are each drawn independently within +-50 % of their nominal values; every draw is run
# with 10 sensor-noise seeds and with each adapter, on the same draws (common random numbers).
# The model starts where the paper's does (k_f 0.1, k_bw 2 pi). Noise of the size the Kalman
# filter assumes (eq. 1.22, as config/sensor_noise.yaml) so that the seeds matter.
# 25 draws x 10 seeds x 4 adapters = 1,000 runs of 1 s.   alqg sweep THIS --out out/robust
version: 1
kind: sweep
name: adapted_robustness
description: 'Section 2.3 over +-50 % of k_f, k_bw_r, k_bw_l, 10 noise seeds, 4 adapters'
base: adapted
set:
  noise.sensor_std: [0.01414213562373095, 0.01414213562373095, 0.01, 0.01]   # sqrt(diag W)
grid:
  adapter.kind: [none, paper, rls, oracle]
  noise.seed: {seeds: 10}
random:
  truth.theta: {relative: 0.5}       # each of the three parameters, independently
samples: 25
seed: 2026
failure:
  metric: rms_tracking_error
  above: 0.5                         # rad/s: 2.6x the paper's adapted run (0.193)
  diverged_above: 100.0              # rad/s
batch_size: auto
