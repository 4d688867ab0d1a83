# Issue 11 family: initial estimates far above the truth (k_f 4-20x, k_bw 3-10x)
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: high_start
description: 'Initial model far above the truth: k_f 0.2-1.0 (truth 0.052), k_bw 190-630'
base: adapted
random:
  controller.theta0[0]: {log_uniform: [0.2, 1.0]}
  controller.theta0[1]: {log_uniform: [190.0, 630.0]}
  controller.theta0[2]: {log_uniform: [190.0, 630.0]}
samples: 3
seed: 1103
