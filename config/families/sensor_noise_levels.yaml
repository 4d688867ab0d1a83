# Issue 11 family: sensor noise at 1, 3 and 10 times sqrt(diag W) of eq. 1.22, noise seeds drawn
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: sensor_noise_levels
description: 'Section 2.3 start with sensor noise 1x, 3x, 10x sqrt(diag W), seeds drawn'
base: sensor_noise
grid:
  noise.sensor_std:
    - [0.01414213562373095, 0.01414213562373095, 0.01, 0.01]      # 1x
    - [0.04242640687119285, 0.04242640687119285, 0.03, 0.03]      # 3x
    - [0.1414213562373095, 0.1414213562373095, 0.1, 0.1]          # 10x
random:
  noise.seed: {integers: [1, 1000000]}
samples: 2
seed: 1104
