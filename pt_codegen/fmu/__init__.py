"""FMI 2.0 co-simulation FMU of a generated step (``pt-codegen fmu DIR``)."""
