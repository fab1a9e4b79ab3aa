"""Dependency-light training on the native vector environments (numpy only).

- :mod:`asvsim.train.policy`: linear / small-MLP policy, observation normalisation, save/load.
- :mod:`asvsim.train.es`: OpenAI-style evolution strategies.
- :mod:`asvsim.train.cem`: the cross-entropy method.
- :mod:`asvsim.train.trainer`: the loop, one population member per block of env rows.
- :mod:`asvsim.train.evaluate`: episodes of a trained policy on the single env.
- :mod:`asvsim.train.output`: the output folder (policy.npz, config.json, curve.csv/png).

It sits in the experiments layer beside :mod:`asvsim.envs` (it imports the envs; nothing in
the envs imports it). See docs/envs.md, "Training".
"""
