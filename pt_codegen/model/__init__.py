"""The mathematics of the paper: the plant, the time-varying gains, the reference and
disturbance signals, the simulated stage, and the schemes (observer + control law) as SymPy."""
