"""Checks of a generated design: back-to-back runs of the C against the Python reference and the
CasADi oracle, the rejection-path cases, and the mutation suite that shows each check can fail."""
