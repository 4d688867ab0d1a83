# Issue 11 family: a body of 2.5 to 12 kg (the paper: 2.5 kg), known to the model as the paper assumes
# A sweep spec (docs/sweeps.md) without an adapter axis: `alqg compare --families` runs every
# draw with every adapter. The adapter section of the base is replaced per run.
version: 1
kind: sweep
name: heavier_body
description: 'Section 2.3 start with a body mass of 2.5 to 12 kg (known constants)'
base: adapted
random:
  constants.m_b: {uniform: [2.5, 12.0]}
  truth.theta[0]: {relative: 0.3}
samples: 3
seed: 1102
