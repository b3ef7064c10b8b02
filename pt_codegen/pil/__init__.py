"""Processor-in-the-loop: the generated step cross-compiled for a Cortex-M, run in QEMU."""
