"""`ballwalk floquet ball-walker --swing contact --no-reset`: the contact-swing gait's MuJoCo
Floquet multipliers (the fixed point of the MuJoCo step map with the plan held, reset off)
beside the rigid nonlinear and linear models' same step (Y. Zheng and K. Yamane, "Optimization
and Control of Cyclic Biped Locomotion on a Rolling Ball": LQR balance, collision model
(17)-(29)), and its one-line refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ballwalk_sim import cli
from ballwalk_sim.analysis.ball_walker_validation import CONTACT_POINT


@pytest.mark.slow
def test_contact_floquet_at_the_operating_point_reproduces_the_readme(capsys):
    """At CONTACT_POINT (long-sole, 0.1 rad/s, T 0.6 s, 30 plan starts): Newton converges on
    a fixed point of the MuJoCo map (measured max |F(x) - x| 0.46, 0.022, 3.9e-5, 1.4e-8) and
    the multipliers are the README's: MuJoCo |mu| 0.3675, 0.3411, 0.2989 (pair), 0.062, ...,
    the rigid nonlinear model's same step 0.3278, the linear model's 0.3267 (spectral radii;
    stated tolerance 0.02). The MuJoCo map is stable and less contracting than the models'.
    Measured 4-15 s in pytest, 24 s with a cold numba cache (load 2.1-2.8 on 2 cores)."""
    argv = ["floquet", "ball-walker", "--swing", "contact", "--no-reset", "--json"]
    argv += ["--variant", CONTACT_POINT.variant, "--speed", str(CONTACT_POINT.speed)]
    argv += ["--step-time", str(CONTACT_POINT.step_time), "--starts", str(CONTACT_POINT.starts)]
    assert cli.main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["swing"], d["variant"], d["reset"]) == ("contact", "long-sole", False)
    assert d["impact_model"] == "paper"
    assert d["residual"] < 1e-6  # a fixed point of the MuJoCo map (measured 1.4e-8)
    assert d["newton_residuals"][0] > 0.1  # the plan's x0 is not one (measured 0.46)
    assert d["spectral_radius"] == pytest.approx(0.37, abs=0.02)
    assert d["prediction"]["spectral_radius"] == pytest.approx(0.33, abs=0.02)
    assert d["linear_model"]["spectral_radius"] == pytest.approx(0.33, abs=0.02)
    # the second and third MuJoCo moduli (README 0.34, 0.30 pair)
    assert np.array(d["multipliers_abs"][1:4]) == pytest.approx([0.34, 0.30, 0.30], abs=0.02)
    # the central differences are converged (measured change 6.5e-4 with half the step)
    assert d["multipliers_fd_change"] < 5e-3


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ([], "--reset-model mujoco or mujoco-deadbeat"),
        (["--reset-model", "nonlinear"], "--reset-model mujoco or mujoco-deadbeat"),
        (["--no-reset", "--reset-model", "mujoco"], "exclude each other"),
        (["--no-reset", "--param", "m2=70"], "drop --param"),
        (["--no-reset", "--impact-model", "rigid-lump"], "drop --impact-model"),
        # a point with no gait (20 rad/s): the plan's own one-line reason
        (["--no-reset", "--speed", "20", "--starts", "2"], "no exact cyclic gait"),
    ],
)
def test_contact_floquet_refusals_are_one_line_errors(extra, needle, capsys):
    """What the contact Floquet map does not cover (the reset on with a rigid prediction, model
    error, the rigid-lump collision map) and a point without a gait: a one-line error, no
    traceback."""
    assert cli.main(["floquet", "ball-walker", "--swing", "contact", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ballwalk: error:") and "\n" not in err
    assert needle in err


def test_swing_is_a_ball_walker_option(capsys):
    assert cli.main(["floquet", "rimless-wheel", "--swing", "contact"]) == 2
    assert "ball walker only" in capsys.readouterr().err
