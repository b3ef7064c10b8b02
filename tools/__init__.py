"""Developer tools run from the repository's root by the Makefile (``python -m tools.<name>``):
benchmarks, cross-compilation and PIL reports, the float32 and elementary-function reports and
the mutation suite.  They are not installed with the package."""
