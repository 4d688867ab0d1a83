# Issue 11 family: other square-wave levels (high 1.5-4, low -1 to 1 rad/s per wheel) and frequencies (1-10 Hz)
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: reference_levels
description: 'Section 2.3 start; square wave of 1-10 Hz, high 1.5-4 and low -1..1 rad/s'
base: adapted
random:
  reference.frequency: {log_uniform: [1.0, 10.0]}
  reference.high: {uniform: [1.5, 4.0]}
  reference.low: {uniform: [-1.0, 1.0]}
samples: 3
seed: 1107
