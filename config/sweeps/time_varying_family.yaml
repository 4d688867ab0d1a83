# Issue 12: the time-varying family around the paper's section 2.4/2.5 experiment. The truth is
# nominal (1 + a sin(2 pi f t + phase)) for all three parameters, with the amplitude a, the
# frequency f (log-uniform from 0.25 to 4 Hz: slower and faster than the paper's 2 Hz) and the
# phase drawn; every draw runs with each adapter on the same truth.
# 50 draws x 4 adapters = 200 runs of 1 s.   alqg sweep THIS --out out/tv_family
version: 1
kind: sweep
name: time_varying_family
description: 'Sections 2.4-2.5 over sine amplitude, frequency and phase of the truth, 4 adapters'
base: time_varying_adapted
grid:
  adapter.kind: [none, paper, rls, oracle]
random:
  truth.variation.amplitude: {uniform: [0.1, 0.9]}         # multiple of nominal (paper: 1.0)
  truth.variation.frequency: {log_uniform: [0.25, 4.0]}    # Hz (paper: 2.0)
  truth.variation.phase: {uniform: [0.0, 6.283185307179586]}   # rad, 0 .. 2 pi
samples: 50
seed: 2026
failure:
  metric: rms_tracking_error
  above: 0.5                         # rad/s
  diverged_above: 100.0              # rad/s
batch_size: auto
