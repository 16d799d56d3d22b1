"""The biped's MuJoCo return map at its post-impact section and its Floquet multipliers beside
the theory's (output following: lambda = Q-bar xi1; passive: the hybrid compass-gait model)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ballwalk_sim.analysis.floquet import FloquetResult, floquet, linear_map_multipliers
from ballwalk_sim.control.semicircular_biped import load_controller_spec
from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.params.semicircular_biped import load, params_from_model
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.semicircular_biped import perturb_section
from ballwalk_sim.sim.semicircular_biped_rollout import build_sim
from ballwalk_sim.theory import compass_gait as cg
from ballwalk_sim.theory import semicircular_biped_reference as ref
from ballwalk_sim.theory.compass_gait import PASSIVE_GUESS, passive_start
from ballwalk_sim.theory.semicircular_biped import xi1_impulse
from ballwalk_sim.theory.semicircular_biped_energy import predict
from ballwalk_sim.theory.semicircular_biped_reference import start_vminus

BIPED_LABELS = ["phi", "theta_stance_dot", "theta_swing_dot"]


class BipedSection:
    """MuJoCo's return map of the biped on the walker's own post-impact section.

    Section coordinates (sim/semicircular_biped.ImpactRecord.section): phi, the half
    inter-leg angle at the crossing (theta+ = [-phi, phi]), and the stance and swing leg rates
    just after the impact. The hip position and velocity follow from the stance leg by rolling
    on its arc foot, so these three are the biped's state at the section. A perturbed state is
    the saved post-impact MuJoCo state shifted by the walker's ``perturb_section``; one map
    evaluation is one step of the walker's own ``BipedSim.run_to_impact``.
    """

    def __init__(self, scenario, settle_steps: int = 6) -> None:
        opts = AsanoOptions.of(scenario)
        self.passive = opts.passive
        overrides = dict(scenario.controller_overrides)
        if opts.tset is not None:
            overrides["tset"] = opts.tset
        if self.passive:
            overrides["passive"] = True
        self.spec = load_controller_spec(scenario.controller, overrides)
        nominal = load(None, opts.model)
        plant = load(scenario.params, opts.model) if scenario.params else nominal
        self.p_nom = params_from_model(nominal.model)
        self.p_true = params_from_model(plant.model)
        self.sim = build_sim(plant, self.spec, nominal=nominal, passive=self.passive)
        if self.passive:
            z0 = passive_start(self.p_true)
            self.sim.start(z0[1], theta=(-z0[0], z0[0]), swing_rate=z0[2])
        else:
            self.sim.start(xi1_impulse(self.p_true) * start_vminus(self.p_nom, self.spec.tset))
        recs = self.sim.run(settle_steps)
        if len(recs) < settle_steps:
            raise NoGaitError(f"biped did not walk {settle_steps} steps: {self.sim.message}")
        self.snap = self.sim.snapshot()
        self.z0 = np.array(recs[-1].section, dtype=float)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        self.sim.restore(self.snap)
        perturb_section(self.sim, np.asarray(z, dtype=float) - self.z0)
        rec = self.sim.run_to_impact()
        return np.full(3, np.nan) if rec is None else np.array(rec.section, dtype=float)

    def predicted(self) -> dict:
        """Output following: lambda = Q-bar xi1 (eqs. 31-32 with R-bar = xi1) for both inertia
        variants, and two zeros (y follows y_d exactly). Passive: none (see the walker's own
        hybrid compass-gait model)."""
        if self.passive:
            gait = cg.fixed_point(self.p_true, np.array(PASSIVE_GUESS), settle=4)
            return {
                "model": "hybrid-ODE compass gait (walker's own)",
                "multipliers": linear_map_multipliers(gait.jacobian)
                if getattr(gait, "jacobian", None) is not None
                else gait.eigenvalues,
            }
        out: dict = {}
        for variant in ("paper", "linear"):
            a = predict(self.p_nom, self.spec.tset, variant)
            out[f"lambda_{variant}"] = a.multiplier if a.valid else None
        nl = ref.reference(self.p_true, self.spec.tset, "nonlinear")
        out["lambda_nonlinear"] = (
            nl.qbar_fd * nl.xi1
            if nl.valid and nl.qbar_fd is not None and nl.xi1 is not None
            else None
        )
        out["multipliers"] = [out["lambda_linear"], 0.0, 0.0]
        return out


def biped_floquet(
    scenario, delta: Sequence[float] = (1e-3, 5e-3, 5e-3), max_iter: int = 3
) -> FloquetResult:
    """Floquet multipliers of the biped's MuJoCo limit cycle beside the theory's."""
    section = BipedSection(scenario)
    res = floquet(
        section,
        section.z0,
        labels=BIPED_LABELS,
        delta=np.asarray(delta),
        tol=1e-9,
        max_iter=max_iter,
    )
    res.extra.update(
        {
            "tset": None if section.passive else section.spec.tset,
            "passive": section.passive,
            "prediction": section.predicted(),
        }
    )
    return res
