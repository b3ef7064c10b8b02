"""Evaluate an op list exactly in its format with numpy (vectorized, for the accuracy sweeps).

numpy's float32 and float64 ``+ - * /`` are the IEEE operations of the format, rounded once,
with no contraction: the same bits as the printed C under ``FLT_EVAL_METHOD == 0`` and
``-ffp-contract=off``, and as the Python reference.
"""
from __future__ import annotations

import numpy as np

from pt_codegen.lowering.elementary.ops import Op

_NP = {"single": np.float32, "double": np.float64}


#: The wider format of ``excess=True``: FLT_EVAL_METHOD 1 for float32, 2 (x87) for float64.
WIDER = {"single": np.float64, "double": np.longdouble}


def evaluate(ops: list[Op], result: str, inputs: dict[str, np.ndarray], precision: str,
             excess: bool = False) -> np.ndarray:
    """``result`` of ``ops`` for the arrays ``inputs`` (converted to the format first);
    ``excess``: computed wider, rounded at the ``rounds`` operations (module docstring)."""
    fmt = _NP[precision]
    dt = WIDER[precision] if excess else fmt
    env: dict[str, np.ndarray] = {k: np.asarray(np.asarray(v, dtype=fmt), dtype=dt) for k, v in inputs.items()}

    def val(a):
        return env[a] if isinstance(a, str) else dt(a)

    with np.errstate(all="ignore"):
        for op in ops:
            a = [val(x) for x in op.args]
            k = op.kind
            if k == "add":
                v = a[0] + a[1]
            elif k == "sub":
                v = a[0] - a[1]
            elif k == "mul":
                v = a[0] * a[1]
            elif k == "div":
                v = a[0] / a[1]
            elif k == "neg":
                v = -a[0]
            elif k == "abs":
                v = np.abs(a[0])
            elif k == "select":
                v = np.where(a[0], a[1], a[2])
            else:
                v = {"lt": np.less, "le": np.less_equal, "gt": np.greater, "ge": np.greater_equal,
                     "eq": np.equal}[k](a[0], a[1])
            if v.dtype != np.bool_:
                v = np.asarray(v, dtype=fmt if op.rounds else dt).astype(dt)
            env[op.target] = v
    return np.asarray(env[result], dtype=fmt)
