"""The Section V reset's step identified on MuJoCo's contact step (``--reset-model mujoco``).

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball", Section V predicts the stance leg's state at touchdown (5) and the post-impact state by
the collision model (17)-(29). In the contact swing both are off MuJoCo's step (the real 4 kg
swing foot's reaction on the stance, MuJoCo's soft impact). Here both are taken from the NOMINAL
model's MuJoCo contact step (never the perturbed plant: model-error scenarios perturb the plant
only) about the plan's orbit, the step from the plan's x0 with the reset off and the plan's qc-,
the swing servo's touchdown target planned from the plan model's own prediction as in the run
(``Theory.end_state``; ``IdentifiedStep``, ``theory.ball_walker.reset_identified``):

(i)  x- = c + A x_start: A by central differences of MuJoCo's single support (start x0 +- h e_k),
     c = x-* - A x0 (exact on the orbit);
(ii) x+ = x+* + J (x_start - x0) + G (qc- - qc-*): MuJoCo's step linearized, central
     differences over the start (the same steps as (i)) and over the servo's qc- entries (the
     other two do not reach the servo: zero columns).

One identification per plan (23 contact steps, ~1 s), cached on disk beside the plans
(``IDENT_VERSION``, keyed by the compiled nominal model, the plan and the options that change
the MuJoCo step). Units: rad, m, s; states [theta0, theta1, theta2, l, rates].
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Plant
from ballwalk_sim.resources import cache_dir
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES
from ballwalk_sim.sim.ball_walker_record import StepRecord
from ballwalk_sim.sim.result import OK
from ballwalk_sim.theory.ball_walker.nominal import Theory
from ballwalk_sim.theory.ball_walker.reset_identified import SERVO_QC, IdentifiedStep

IDENT_VERSION = "bw-mjreset-2"  # 2: the servo's target from the plan model's prediction
# central-difference steps of A (rad, rad, rad, m, rad/s, ..., m/s)
DELTA = np.array([1e-4, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3])
DELTA_QC = 1e-3  # rad/s, m/s: central-difference step of G over qc-
_MEMORY: dict[str, IdentifiedStep] = {}


@dataclass(frozen=True)
class OrbitStep:
    """One nominal MuJoCo contact step (reset off) from ``x_start``: its x- and x+ (8,), roll
    (rad), duration (s)."""

    x_start: np.ndarray
    x_minus: np.ndarray
    x_plus: np.ndarray
    roll: float
    duration: float


class NominalContactStep:
    """The nominal model's MuJoCo contact step with the reset off (the plan's qc-), the swing
    servo heading to the touchdown planned from the plan model's prediction (as in the run)."""

    def __init__(self, plant: Plant, theory: Theory, options) -> None:
        self.plant = plant  # the NOMINAL plant (no --param)
        self.theory = dataclasses.replace(
            theory, p_plant=theory.p_nom, reset_model="linear", identified=None
        )
        self.opts = dataclasses.replace(
            options,
            reset=False,
            steps=1,
            noise_sigma=0.0,
            push=None,
            speed_correction=False,
            reset_model="linear",
        )
        self.x0 = np.asarray(theory.x0, float)
        self.evaluations = 0

    def step(self, x_start: np.ndarray, qc: np.ndarray | None = None) -> OrbitStep | None:
        """The step from ``x_start`` with the swing's qc- (None: the plan's). None when it
        fails (fall, no touchdown)."""
        th = self.theory
        if qc is not None:
            th = dataclasses.replace(th, qc_minus=np.asarray(qc, float))
        d = np.asarray(x_start, float) - self.x0
        offset = {n: float(v) for n, v in zip(STATE_NAMES, d) if v != 0.0}
        opts = dataclasses.replace(self.opts, init_perturbation=offset)
        self.evaluations += 1
        r = BallWalkerRun(self.plant, th, opts).run()
        if r.status != OK or not r.steps or r.steps[0].x_plus is None:
            return None
        rec: StepRecord = r.steps[0]
        return OrbitStep(
            np.asarray(rec.x0, float),
            np.asarray(rec.x_minus, float),
            np.asarray(rec.x_plus, float),
            float(rec.roll),
            float(rec.duration),
        )


def identify(plant: Plant, theory: Theory, options) -> IdentifiedStep:
    """(i) A, c and (ii) J, G of the nominal MuJoCo contact step about the plan's orbit
    (module docstring); ``plant`` must be the nominal plant."""
    if theory.x0 is None or theory.qc_minus is None:
        raise BallwalkError("reset model mujoco: no plan to identify the MuJoCo step about")
    ns = NominalContactStep(plant, theory, options)
    x0, qc = ns.x0, np.asarray(theory.qc_minus, float)
    orbit = ns.step(x0)

    def central(plus: tuple, minus: tuple) -> tuple[OrbitStep, OrbitStep]:
        hi, lo = ns.step(*plus), ns.step(*minus)
        if orbit is None or hi is None or lo is None:
            raise BallwalkError("reset model mujoco: a contact step near the plan's orbit fails")
        return hi, lo

    eye8, eye5 = np.eye(8), np.eye(5)
    A, J, G = np.zeros((8, 8)), np.zeros((8, 8)), np.zeros((8, 5))
    for k in range(8):
        h = DELTA[k]
        hi, lo = central((x0 + h * eye8[k],), (x0 - h * eye8[k],))
        A[:, k] = (hi.x_minus - lo.x_minus) / (2.0 * h)
        J[:, k] = (hi.x_plus - lo.x_plus) / (2.0 * h)
    c = orbit.x_minus - A @ x0
    for k in SERVO_QC:
        h = DELTA_QC
        hi, lo = central((x0, qc + h * eye5[k]), (x0, qc - h * eye5[k]))
        G[:, k] = (hi.x_plus - lo.x_plus) / (2.0 * h)
    return IdentifiedStep(A, c, x0, qc, orbit.x_plus, J, G)


def model_key(plant: Plant, theory: Theory, options) -> str:
    """The cache key: the compiled nominal model (MJB bytes), the plan (x0, qc-, T), the
    controller spec and the options that change the MuJoCo step."""
    m = plant.model
    buf = np.zeros(mujoco.mj_sizeModel(m), dtype=np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    text = json.dumps(
        [
            IDENT_VERSION,
            np.asarray(theory.x0, float).tolist(),
            np.asarray(theory.qc_minus, float).tolist(),
            float(theory.step_time),
            float(theory.period),
            repr(theory.cspec),
            theory.p_nom.key(),
            theory.plan_model,
            options.swing_mass,
            options.swing_compensation,
            bool(options.bounded),
        ]
    )
    h = hashlib.sha256(buf.tobytes())
    h.update(text.encode())
    return h.hexdigest()[:32]


def identified_step(plant: Plant, theory: Theory, options) -> IdentifiedStep:
    """``identify``'s pieces, from memory, the disk cache or computed (then stored)."""
    key = model_key(plant, theory, options)
    if key in _MEMORY:
        return _MEMORY[key]
    folder = cache_dir("plans")
    path = None if folder is None else folder / f"mjreset-{key}.npz"
    if path is not None and path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["version"]) == IDENT_VERSION:
                    step = IdentifiedStep(
                        **{f.name: z[f.name] for f in dataclasses.fields(IdentifiedStep)}
                    )
                    _MEMORY[key] = step
                    return step
        except (OSError, ValueError, KeyError):
            pass  # an unreadable entry is recomputed and overwritten
    step = identify(plant, theory, options)
    _MEMORY[key] = step
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, version=IDENT_VERSION, **step.arrays())
        tmp.replace(path)
    return step
