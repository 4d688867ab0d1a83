# Issue 11 family: the section 2.4 truth varying at 2, 5 and 10 Hz, amplitude and phase drawn
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: fast_variation
description: 'Section 2.4 truth: sine of 2, 5 and 10 Hz, amplitude 0.3-1.0, phase drawn'
base: time_varying
grid:
  truth.variation.frequency: [2.0, 5.0, 10.0]     # Hz (the paper: 2)
random:
  truth.variation.amplitude: {uniform: [0.3, 1.0]}
  truth.variation.phase: {uniform: [0.0, 6.283185307179586]}
samples: 1
seed: 1105
