# Issue 11 family: right and left motor bandwidths drawn independently (+-60 % of 20 pi)
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: asymmetric_motors
description: 'Section 2.3 start; k_bw_r, k_bw_l drawn independently within +-60 % of 20 pi'
base: adapted
random:
  truth.theta[1]: {relative: 0.6}
  truth.theta[2]: {relative: 0.6}
  truth.theta[0]: {relative: 0.3}
samples: 3
seed: 1101
