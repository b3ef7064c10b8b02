"""Gain sweeps and Monte Carlo studies: a batch simulator in C driven by Dask."""
