# Issue 11 family: control periods of 0.5 and 2 ms (the paper: 1 ms)
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: control_periods
description: 'Section 2.3 start at control periods of 0.5 and 2 ms'
base: adapted
grid:
  dt: [0.0005, 0.002]
random:
  truth.theta[0]: {relative: 0.3}
samples: 2
seed: 1108
