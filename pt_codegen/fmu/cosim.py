"""Closed loop of the FMU with the plant, through FMPy: the co-simulation master of
:func:`pt_codegen.sim.simulate.simulate_sampled` (same plant, RK4 sub-steps, command held), with the
FMU as the controller: at each communication point t_k it sets the inputs, reads the outputs
(the step's u(t_k)) and calls ``fmi2DoStep(t_k, Ts)``."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from pt_codegen.pil.trace import design_of
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import PyStepper


class FmuStepper:
    """The FMU behind the stepper interface simulate_sampled drives."""

    def __init__(self, fmu: Path) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu))
        vars_ = {v.name: v for v in self.md.modelVariables}
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.vr_in = [vars_[n].valueReference for n in self.inputs]
        self.vr_out = [vars_[n].valueReference for n in self.outputs]
        self.vr_status = vars_["status"].valueReference
        self.ts = float(self.md.defaultExperiment.stepSize)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="controller")
        self.fmu.instantiate()
        self.live = False

    def reset(self) -> None:
        if self.live:
            self.fmu.reset()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.live, self.t = True, 0.0

    def state(self) -> dict:
        """No state is exposed by the FMU (simulate_sampled then holds u = 0 before a delayed first command)."""
        return {}

    def step(self, inputs: dict[str, float]):
        self.fmu.setReal(self.vr_in, [float(inputs[n]) for n in self.inputs])
        vals = self.fmu.getReal(self.vr_out)
        status = self.fmu.getInteger([self.vr_status])[0]
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=self.ts)
        self.t += self.ts
        return status, dict(zip(self.outputs, vals))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def closed_loop(fmu: Path, gen_dir: Path, steps: int) -> dict:
    """u and x1 of the FMU's closed loop and of the Python reference's, and their largest
    differences (the same plant integration, so equal steps give equal trajectories)."""
    design = design_of(gen_dir)
    st = FmuStepper(fmu)
    try:
        a = simulate_sampled(design, t_end=steps * design.Ts, stepper=st)
    finally:
        st.close()
    b = simulate_sampled(design, t_end=steps * design.Ts, stepper=PyStepper(gen_dir))
    return {"steps": len(a.u), "max_du": float(np.max(np.abs(a.u - b.u))), "max_dx1": float(np.max(np.abs(a.x1 - b.x1))),
            "bit_equal_u": bool(np.array_equal(a.u.view(np.uint64), b.u.view(np.uint64))),
            "max_abs_u": float(np.max(np.abs(b.u))), "final_e1": float(abs(a.x1[-1] - a.xd[-1]))}
