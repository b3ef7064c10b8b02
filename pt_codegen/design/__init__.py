"""Designs: a scheme with its parameters, their specifications and ranges, the presets, and the
feasibility checks run before anything is generated."""
