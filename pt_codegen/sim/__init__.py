"""Closed-loop simulation: continuous and sampled runs, the experiment section on the simulated
stage, and batch sweeps in C on Dask."""
