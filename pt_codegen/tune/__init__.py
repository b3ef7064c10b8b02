"""``pt-codegen tune``: a scheme's gains searched on the sweep engine, within the gain conditions.

* :mod:`.space`: which keys are searched (from the scheme's SPECS and the generated step's params
  struct) and over which ranges;
* :mod:`.objective`: the objective, stated once (the cases taken from the robustness scoreboard);
* :mod:`.feasible`: the conditions a candidate must meet before it is simulated;
* :mod:`.evaluate`: a batch of candidates x cases as one plan of the sweep engine;
* :mod:`.search`: the seeded Optuna loop (ask a batch, run it, tell in a fixed order);
* :mod:`.output`: the tuned design file, its report and the convergence PNG (named after the design file).

Layer: below ``commands``/``reports``, above ``sweep`` and ``analysis`` (pyproject's contract).
"""
