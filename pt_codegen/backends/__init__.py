"""Backends: each prints the lowered op list (:mod:`pt_codegen.lowering`) in its own language,
with its own printer and configuration (``c/``, ``python/``; templates in the top-level
``templates/<target>/``), or evaluates the step list before lowering (``casadi/``)."""
