"""Measure the rimless wheel's MuJoCo contact settings against the nonlinear reference.

Prints, for the bundled settings and a few alternatives, the error of the mean impact ratio
v+/v- against the reference R-bar, of the limit-cycle pre-impact speed, and of the
finite-difference Q-bar at T_set = 0.7 s (the table documented in
models/rimless_wheel_torso.xml). Usage: python scripts/rimless_contact_study.py
"""

from __future__ import annotations

from ballwalk_sim import plant as P
from ballwalk_sim.analysis.rimless_wheel_stability import measure_stability
from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.params import rimless_wheel as RP
from ballwalk_sim.sim import rimless_wheel_rollout as RS
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref

CASES = [
    ("bundled (h 2e-4, solref 4e-4 10, stiff solimp)", {}, None),
    ("foot radius 0.002 m", {"foot_radius": 0.002}, None),
    ("friction 1.0", {"friction": 1.0}, None),
    ("MuJoCo default solimp", {}, [0.9, 0.95, 0.001, 0.5, 2]),
    ("timestep 1e-3, solref 2e-3 10", {"timestep": 1e-3, "contact_timeconst": 2e-3}, None),
    (
        "default solref 0.02 1 and solimp",
        {"contact_timeconst": 0.02, "contact_dampratio": 1.0},
        [0.9, 0.95, 0.001, 0.5, 2],
    ),
    ("dampratio 1", {"contact_dampratio": 1.0}, None),
]


def study(label: str, overrides: dict, solimp: list[float] | None, tset: float = 0.7) -> None:
    plant = RP.load(overrides)
    if solimp is not None:
        for g in RP.CONTACT_GEOMS:
            plant.spec.geom(g).solimp = solimp
        plant.model = P.compile_spec(plant.spec)
    p = RP.wheel_params(plant)
    ref = rw_ref.numeric(p, tset, linear=False)
    sim = RS.build_sim(plant, load_controller_spec(None, tset=tset))
    ms = measure_stability(sim, ref.vplus_eq, settle_steps=6)
    if ms.status != "ok":
        print(f"{label:48s} {ms.status}: {ms.message}")
        return
    print(
        f"{label:48s} ratio {100 * (ms.rbar / ref.rbar - 1):+.3f} %  "
        f"v- {100 * (ms.vminus_eq / ref.vminus_eq - 1):+.3f} %  "
        f"Q-bar {ms.qbar_fd - ref.qbar_fd:+.4f}"
    )


if __name__ == "__main__":
    for case in CASES:
        study(*case)
