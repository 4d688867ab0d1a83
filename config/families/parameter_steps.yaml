# Issue 11 family: every parameter steps by a factor of 1/3 to 3 at 0.2-0.8 s
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: parameter_steps
description: 'Parameter steps: factors 1/3-3 on each parameter at 0.2-0.8 s'
base: step_change
random:
  truth.variation.factors[0]: {log_uniform: [0.333, 3.0]}
  truth.variation.factors[1]: {log_uniform: [0.333, 3.0]}
  truth.variation.factors[2]: {log_uniform: [0.333, 3.0]}
  truth.variation.step_time: {uniform: [0.2, 0.8]}
samples: 3
seed: 1106
