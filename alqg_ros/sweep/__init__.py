"""
Monte Carlo sweeps of scenarios on Dask (``alqg sweep``, docs/sweeps.md).

Outside :mod:`alqg_ros.core` on purpose: it needs YAML, Dask, pyarrow and matplotlib, while the
runs themselves call the same pure core functions as ``alqg sim``.
"""
