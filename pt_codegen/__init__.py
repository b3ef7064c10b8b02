"""pt-codegen: prescribed-time ESO + sliding-mode control, from symbolic design to verified C99.

Pipeline: ``design`` -> ``discretize.build_step`` (StepProgram) -> ``lowering`` (the whole step,
then single operations) -> ``backends`` (C, Python; CasADi evaluates before lowering).
"""
