"""Bad input and faults (issue 13): each defect found, reproduced through the CLI or the API.

Every case ends in exit 0 with a recorded status, or exit 2 with one line on stderr; nothing is
simulated or written before the input is known to be good.
"""

from __future__ import annotations

import json
import os
import pickle
import stat
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from ballwalk_sim.cli import main
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.resources import model_path
from ballwalk_sim.sim.result import OK, FieldsRecord, RolloutResult, Trace
from ballwalk_sim.sim.rundir import load_run, save_run
from ballwalk_sim.sim.scenario import Scenario

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    """main() in-process; returns (exit code, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_user_error(capsys, *argv: str, says: str = "") -> str:
    """Exit 2 with exactly one line on stderr, no traceback, not 'internal error'."""
    code, _, err = run_cli(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert "internal error" not in err and "Traceback" not in err
    assert says.lower() in err.lower(), err
    return err


RIMLESS = ("rollout", "rimless-wheel", "--steps", "2")
BIPED = ("rollout", "biped", "--steps", "2")


def rimless_spec(tmp_path: Path, base: str = "", axes: str = "", name: str = "s.toml") -> Path:
    text = textwrap.dedent(
        """
        [sweep]
        name = "bad"
        [base]
        walker = "rimless-wheel"
        steps = 2
        {base}
        {axes}
        """
    ).format(base=base, axes=axes)
    path = tmp_path / name
    path.write_text(text)
    return path


# --- 1. sweeps: every key checked against the walker before any case runs ----------------------


@pytest.mark.parametrize(
    ("base", "axes", "says"),
    [
        ("", '[[axes]]\npath = "init_perturbation.typo"\nvalues = [0.0, 0.1]', "typo"),
        ("options = { tsett = 1.5 }", "", "tsett"),
        ("", '[[axes]]\npath = "params.bogus"\nvalues = [1.0, 2.0]', "bogus"),
        ("", '[[axes]]\npath = "controller_overrides.kpp"\nvalues = [1.0, 2.0]', "kpp"),
        ("", '[[axes]]\npath = "options.tset"\nvalues = ["slow", "fast"]', "tset"),
        ("options = { passive = 1 }", "", "passive"),
    ],
)
def test_sweep_keys_are_checked_before_any_case_runs(tmp_path, capsys, base, axes, says):
    spec = rimless_spec(tmp_path, base, axes)
    out = tmp_path / "out"
    assert_user_error(capsys, "sweep", spec, "--out", out, says=says)
    assert not out.exists()  # nothing written


@pytest.mark.parametrize(
    ("options", "says"),
    [('{ starts = "many" }', "starts"), ('{ swing = "legs" }', "swing"), ("{ sped = 1 }", "sped")],
)
def test_ball_walker_sweep_options_are_typed(tmp_path, options, says):
    from ballwalk_sim.sweep_spec import load_sweep_spec

    spec = tmp_path / "bw.toml"
    spec.write_text(f'[base]\nwalker = "ball-walker"\nsteps = 1\noptions = {options}\n')
    with pytest.raises(BallwalkError, match=says):
        load_sweep_spec(spec)


def test_ball_walker_linear_sweep_refuses_an_ignored_init_perturbation(tmp_path):
    from ballwalk_sim.sweep_spec import load_sweep_spec

    spec = tmp_path / "bw.toml"
    spec.write_text(
        '[base]\nwalker = "ball-walker"\nsteps = 1\noptions = { linear = true }\n'
        '[[axes]]\npath = "init_perturbation.theta0"\nvalues = [0.0, 0.01]\n'
    )
    with pytest.raises(BallwalkError, match="MuJoCo runs only"):
        load_sweep_spec(spec)


def test_sweep_with_known_keys_still_parses(tmp_path):
    from ballwalk_sim.sweep_spec import load_sweep_spec

    spec = rimless_spec(
        tmp_path,
        "options = { tset = 0.7 }\ninit_perturbation = { dv_plus = 0.0 }",
        '[[axes]]\npath = "params.hub_mass"\nvalues = [1.0, 1.2]\n'
        '[[axes]]\npath = "controller_overrides.tset"\nvalues = [0.6, 0.7]',
    )
    assert len(load_sweep_spec(spec).expand()) == 4


# --- 2. a run folder holds one run, written whole ---------------------------------------------


@dataclass(frozen=True)
class _Impact(FieldsRecord):
    vminus: float


@dataclass(frozen=True)
class _TimedStep(FieldsRecord):
    roll: float
    reset_wall_s: float


def _result(with_trace: bool, value: float) -> RolloutResult:
    trace = None
    if with_trace:
        trace = Trace(np.array([0.0, 0.1]), np.ones((2, 4)) * value, np.array([0, 1]))
    return RolloutResult("rimless-wheel", OK, "", [_Impact(value)], {"x": value}, trace)


def test_reused_out_folder_does_not_mix_two_runs(tmp_path):
    d = tmp_path / "D"
    save_run(d, Scenario("rimless-wheel", steps=2), _result(True, 1.0))
    save_run(d, Scenario("rimless-wheel", steps=3), _result(False, 2.0))
    assert not (d / "trace.npz").exists()  # the first run's trace is gone with it
    assert json.loads((d / "scenario.json").read_text())["steps"] == 3
    with pytest.raises(BallwalkError, match="no trace"):
        load_run(d)


def test_killed_run_folder_write_keeps_the_old_run_whole(tmp_path, monkeypatch):
    d = tmp_path / "D"
    save_run(d, Scenario("rimless-wheel", steps=2), _result(True, 1.0))

    def crash(self, path):
        raise KeyboardInterrupt  # killed while writing the trace

    monkeypatch.setattr(Trace, "save", crash)
    with pytest.raises(KeyboardInterrupt):
        save_run(d, Scenario("rimless-wheel", steps=3), _result(True, 2.0))
    scenario, result, trace = load_run(d)
    assert scenario.steps == 2 and result["x"] == 1.0 and trace.qpos[0, 0] == 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]  # no temp folder left


def test_out_folder_holding_other_files_is_refused_before_simulating(tmp_path, capsys):
    d = tmp_path / "D"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    assert_user_error(capsys, *RIMLESS, "--out", d, says="other files")
    assert sorted(p.name for p in d.iterdir()) == ["notes.txt"]


# --- 3. noise, 4. push, NaN state -------------------------------------------------------------


@pytest.mark.parametrize("cmd", [RIMLESS, BIPED])
@pytest.mark.parametrize("noise", ["-1", "nan", "inf"])
def test_negative_or_nan_noise_is_refused_for_every_walker(capsys, cmd, noise):
    assert_user_error(capsys, *cmd, f"--noise={noise}", says="noise")


@pytest.mark.parametrize("push", ["1:inf", "1:nan", "1:-inf", "5:1.0", "2:1.0", "-1:1.0"])
def test_non_finite_or_out_of_run_push_is_an_error(capsys, push):
    assert_user_error(capsys, *RIMLESS, f"--push={push}", says="push")


@pytest.mark.parametrize(("walker", "first_impact_s"), [("rimless-wheel", 1.1), ("biped", 0.9)])
def test_nan_state_is_diverged_at_the_time_it_appeared(capsys, walker, first_impact_s):
    code, out, err = run_cli(
        capsys, "rollout", walker, "--steps", "3", "--push", "1:1e300", "--json"
    )
    assert code == 0, err
    res = json.loads(out)  # stdout is the JSON alone (MuJoCo's warning is not printed into it)
    assert res["status"] == "diverged", res
    t = float(res["message"].rsplit("t = ", 1)[1].split()[0])
    # the push acts after the first impact: the state turns non-finite then, not at t = 0
    assert t > first_impact_s, res["message"]
    assert t == pytest.approx(res["steps"][0]["t_impact"], abs=0.15)


# --- 5. no gait exits non-zero ------------------------------------------------------------------


def test_rollout_without_a_gait_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "D"
    assert_user_error(capsys, *BIPED, "--tset", "3", "--out", out, says="no biped gait")
    assert not out.exists()


@pytest.mark.slow
def test_ball_walker_rollout_without_a_gait_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("BALLWALK_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "D"
    argv = ("rollout", "ball-walker", "--speed", "0.4", "--bounded", "--starts", "2")
    assert_user_error(capsys, *argv, "--steps", "1", "--out", out, says="no exact cyclic gait")
    assert not out.exists()


@pytest.mark.slow
def test_infeasible_plan_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("BALLWALK_CACHE", "off")
    out = tmp_path / "plan"
    argv = ("plan", "ball-walker", "--speed", "0.4", "--starts", "4", "--out", out)
    assert_user_error(capsys, *argv, says="no exact cyclic gait")
    assert not out.exists()


# --- 6. user errors are one line, exit 2 (never "internal error") ----------------------------


def test_negative_seed_is_a_user_error(capsys):
    assert_user_error(capsys, *RIMLESS, "--seed", "-1", says="--seed")


@pytest.mark.parametrize(
    "argv",
    [
        RIMLESS,
        ("stability", "rimless-wheel", "--tset", "0.7"),
        ("validate", "--walker", "rimless-wheel", "--quick"),
    ],
)
def test_out_that_is_a_file_or_unwritable_is_refused_first(tmp_path, capsys, argv):
    f = tmp_path / "file"
    f.write_text("keep")
    assert_user_error(capsys, *argv, "--out", f, says="is a file")
    assert_user_error(capsys, *argv, "--out", f / "sub", says="is a file")
    assert f.read_text() == "keep"


def test_sweep_out_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("keep")
    spec = rimless_spec(tmp_path)
    assert_user_error(capsys, "sweep", spec, "--out", f, says="is a file")
    assert f.read_text() == "keep"


def test_unwritable_video_is_refused_before_simulating(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    out = tmp_path / "D"
    assert_user_error(capsys, *RIMLESS, "--out", out, "--video", f / "v.mp4", says="--video")
    assert not out.exists()  # refused before the run, so no run folder either


def test_render_of_a_file_or_a_corrupt_trace_is_a_user_error(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert_user_error(capsys, "render", f, says="not a run folder")
    d = tmp_path / "D"
    save_run(d, Scenario("rimless-wheel", steps=2), _result(True, 1.0))
    (d / "trace.npz").write_bytes(b"PK\x03\x04 this is not a zip")
    assert_user_error(capsys, "render", d, says="trace")
    (d / "trace.npz").write_bytes(pickle.dumps({"time": [0.0]}))
    assert_user_error(capsys, "render", d, says="trace")


def _model_without_actuator(tmp_path: Path) -> Path:
    text = model_path("rimless_wheel_torso.xml").read_text()
    start, end = text.index("<actuator>"), text.index("</actuator>") + len("</actuator>")
    path = tmp_path / "no_actuator.xml"
    path.write_text(text[:start] + text[end:])
    return path


def test_model_lacking_the_walkers_parts_is_a_user_error(tmp_path, capsys):
    no_act = _model_without_actuator(tmp_path)
    assert_user_error(capsys, *RIMLESS, "--model", no_act, says="actuator 'u'")
    biped_model = model_path("semicircular_biped.xml")
    assert_user_error(capsys, *RIMLESS, "--model", biped_model, says="body 'hub'")
    assert_user_error(
        capsys, "stability", "rimless-wheel", "--model", biped_model, says="not a rimless-wheel"
    )


def test_binary_controller_file_is_a_user_error(tmp_path, capsys):
    f = tmp_path / "ctrl.toml"
    f.write_bytes(bytes(range(256)))
    assert_user_error(capsys, *RIMLESS, "--controller", f, says="not a TOML text file")


def test_oversized_sweep_grid_is_refused_unless_raised(tmp_path, capsys):
    huge = rimless_spec(tmp_path, axes='[[axes]]\npath = "options.tset"\nrange = [0.5, 1.0, 1e12]')
    assert_user_error(capsys, "sweep", huge, "--out", tmp_path / "o", says="--max-cases")
    grid = rimless_spec(
        tmp_path,
        axes='[[axes]]\npath = "options.tset"\nrange = [0.5, 1.0, 30]\n'
        '[[axes]]\npath = "init_perturbation.dv_plus"\nrange = [0.0, 0.1, 30]',
        name="grid.toml",
    )
    from ballwalk_sim.sweep_spec import load_sweep_spec

    with pytest.raises(BallwalkError, match="900 cases"):
        load_sweep_spec(grid, max_cases=899)
    assert len(load_sweep_spec(grid, max_cases=900).expand()) == 900


# --- 7. the plan cache cannot run code, checks its entries, recomputes bad ones ---------------


class _Payload:
    """A pickle that would leave a marker file if loading it ran code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_plan_cache_recomputes_foreign_entries_and_runs_no_code(tmp_path, monkeypatch):
    from ballwalk_sim.theory.ball_walker import plan_cache as pc
    from ballwalk_sim.theory.ball_walker.gait import GaitPlan

    monkeypatch.setenv("BALLWALK_CACHE", str(tmp_path))
    plan = GaitPlan([], None, 0.0, 1.5, 0.5, 0.2, True, message="toy")
    marker = tmp_path / "code_ran"
    for n, content in enumerate(
        [
            pickle.dumps(["a valid pickle", "of the wrong type"]),
            pickle.dumps(_Payload(marker)),
            b"\x00garbage",
            b"",
        ]
    ):
        key = f"k{n}"
        for suffix in (".pkl", ".npz"):  # where the old and the new format keep an entry
            (tmp_path / "plans").mkdir(exist_ok=True)
            (tmp_path / "plans" / f"{key}{suffix}").write_bytes(content)
        pc._MEMORY.clear()
        got = pc.cached(key, lambda: plan)
        assert isinstance(got, GaitPlan) and got.message == "toy"
    assert not marker.exists()


def test_plan_cache_entry_roundtrip_is_exact_and_versioned(tmp_path, monkeypatch):
    from ballwalk_sim.plant import load_plant
    from ballwalk_sim.theory.ball_walker import plan_cache as pc
    from ballwalk_sim.theory.ball_walker.gait import plan_gait
    from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS, BallWalkerParams
    from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

    p = BallWalkerParams.from_model(load_plant(MODEL, PARAMETERS).model)
    plan = plan_gait(p, 0.2, 0.5, 2, 0, 1, True, load_controller_spec())
    path = tmp_path / "e.npz"
    path.write_bytes(pc.entry_bytes(plan))
    back = pc.read_entry(path)
    assert back is not None and back.params == plan.params and back.spec == plan.spec
    assert json.dumps(back.to_json(), default=repr) == json.dumps(plan.to_json(), default=repr)
    for a, b in zip(back.optima, plan.optima):
        np.testing.assert_array_equal(a.x0, b.x0)
        assert a.x0.dtype == b.x0.dtype
    with monkeypatch.context() as m:
        m.setattr(pc, "CACHE_VERSION", "bw-plan-0")
        path.write_bytes(pc.entry_bytes(plan))  # an entry of another version
    assert pc.read_entry(path) is None


# --- 8. zero counts, descending ranges ---------------------------------------------------------


@pytest.mark.parametrize("flag", ["--workers", "--batch-size", "--threads"])
def test_sweep_zero_counts_are_refused(tmp_path, capsys, flag):
    out = tmp_path / "o"
    assert_user_error(capsys, "sweep", rimless_spec(tmp_path), flag, "0", "--out", out, says=flag)
    assert not out.exists()


def test_plan_zero_workers_and_descending_tset_are_refused(capsys):
    assert_user_error(capsys, "plan", "ball-walker", "--workers", "0", says="--workers")
    assert_user_error(capsys, "stability", "biped", "--tset", "1.1:0.3:5", says="descends")


@pytest.mark.parametrize("cmd", [("stability", "rimless-wheel"), RIMLESS])
def test_huge_tset_is_a_user_error_not_an_overflow(capsys, cmd):  # found by the fuzz test
    assert_user_error(capsys, *cmd, "--tset", "1e300", says="--tset")


# --- 9. leftovers --------------------------------------------------------------------------------


def test_validate_unknown_walker_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "D"
    assert_user_error(capsys, "validate", "--walker", "foo", "--out", out, says="unknown walker")
    assert not out.exists()


def test_sweep_ray_without_ray_leaves_nothing_blocking_a_rerun(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    monkeypatch.delitem(sys.modules, "ray", raising=False)
    spec, out = rimless_spec(tmp_path), tmp_path / "o"
    assert_user_error(capsys, "sweep", spec, "--executor", "ray", "--out", out, says="Ray")
    assert not (out / "sweep.json").exists()
    code, _, err = run_cli(capsys, "sweep", spec, "--out", out, "--no-plots", "--workers", "1")
    assert code == 0, err


# --- 10. one sweep at a time in a folder ---------------------------------------------------------


def test_second_sweep_on_a_locked_folder_names_the_holder(tmp_path, capsys):
    from ballwalk_sim.sweep import sweep_lock

    spec, out = rimless_spec(tmp_path), tmp_path / "o"
    with sweep_lock(out):
        err = assert_user_error(capsys, "sweep", spec, "--out", out, "--resume", says="in use")
        assert f"pid {os.getpid()}" in err
    assert not (out / "sweep.json").exists()


# --- 11. same seed, byte-identical result files; one file mode ------------------------------


@pytest.mark.parametrize("cmd", [RIMLESS, BIPED])
def test_same_seed_gives_byte_identical_result_files(tmp_path, capsys, cmd):
    runs = []
    for name in ("a", "b"):
        code, out, err = run_cli(capsys, *cmd, "--noise", "0.1", "--json", "--out", tmp_path / name)
        assert code == 0, err
        runs.append(out)
    assert runs[0] == runs[1]
    for f in ("scenario.json", "result.json", "trace.npz"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    timing = json.loads((tmp_path / "a" / "timing.json").read_text())
    assert set(timing) == {"summary", "steps"}
    modes = {stat.S_IMODE((tmp_path / "a" / f).stat().st_mode) for f in os.listdir(tmp_path / "a")}
    assert len(modes) == 1, modes  # JSON and npz alike


def test_timings_are_kept_out_of_the_rollout_json():
    res = RolloutResult(
        "ball-walker",
        OK,
        "",
        [_TimedStep(0.1, 0.01)],
        {"mean_speed": 0.2, "wall_s": 1.5, "physics_steps_per_s": 1e5},
    )
    j = res.to_json()
    assert "wall_s" not in j and "physics_steps_per_s" not in j
    assert j["steps"] == [{"roll": 0.1}] and j["mean_speed"] == 0.2
    assert res.timing_json() == {
        "summary": {"wall_s": 1.5, "physics_steps_per_s": 1e5},
        "steps": [{"reset_wall_s": 0.01}],
    }


def test_sweep_result_files_are_byte_identical_and_timings_separate(tmp_path, capsys):
    spec = rimless_spec(tmp_path, axes='[[axes]]\npath = "noise_sigma"\nvalues = [0.0, 0.1]')
    files = []
    for name in ("a", "b"):
        out = tmp_path / name
        code, _, err = run_cli(capsys, "sweep", spec, "--out", out, "--no-plots", "--workers", "1")
        assert code == 0, err
        files.append({p.name: p.read_bytes() for p in sorted((out / "results").iterdir())})
        lines = (out / "timings.jsonl").read_text().splitlines()
        assert len(lines) == 2 and all(json.loads(x)["wall_s"] > 0 for x in lines)
        modes = {stat.S_IMODE(p.stat().st_mode) for p in out.glob("summary.*")}
        modes |= {stat.S_IMODE(p.stat().st_mode) for p in (out / "results").iterdir()}
        assert len(modes) == 1, modes
    assert files[0] == files[1] and len(files[0]) == 2
    assert all(b"wall_s" not in content for content in files[0].values())


def test_oversized_render_frame_is_diagnosed_as_such(tmp_path, capsys, monkeypatch):
    import mujoco

    d = tmp_path / "D"
    save_run(d, Scenario("rimless-wheel", steps=2), _result(True, 0.0))
    assert_user_error(capsys, "render", d, "--width", "9000", "--height", "9000", says="too large")

    def incomplete(*args, **kwargs):  # what EGL/OSMesa say for a frame above their maximum
        raise RuntimeError("Offscreen framebuffer is not complete, error 0x8cd6")

    monkeypatch.setattr(mujoco, "Renderer", incomplete)
    err = assert_user_error(capsys, "render", d, "--width", "8000", says="8000x480 frame")
    assert "no OpenGL backend" not in err


@pytest.mark.slow
def test_ball_walker_same_seed_gives_byte_identical_result_files(tmp_path, capsys):
    argv = ("rollout", "ball-walker", "--steps", "2", "--starts", "2", "--noise", "0.1", "--json")
    runs = []
    for name in ("a", "b"):
        code, out, err = run_cli(capsys, *argv, "--out", tmp_path / name)
        assert code == 0, err
        runs.append(out)
    assert runs[0] == runs[1]  # was: wall_s, physics_steps_per_s, steps[].reset_wall_s
    for f in ("scenario.json", "result.json", "trace.npz"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    timing = json.loads((tmp_path / "a" / "timing.json").read_text())
    assert timing["summary"]["wall_s"] > 0 and "reset_wall_s" in timing["steps"][0]


def test_plan_json_has_no_timing_and_is_byte_identical(tmp_path, capsys):
    """Item 11 for `plan`: the same seed gives byte-identical plan JSON on stdout and in
    plan.json; the wall time goes to timing.json."""
    argv = ("plan", "ball-walker", "--unbounded", "--starts", "4", "--workers", "1", "--json")
    code1, out1, _ = run_cli(capsys, *argv, "--out", str(tmp_path / "a"))
    code2, out2, _ = run_cli(capsys, *argv, "--out", str(tmp_path / "b"))
    assert code1 == code2 == 0 and out1 == out2 and "wall_s" not in json.loads(out1)
    a, b = (tmp_path / d / "plan.json" for d in ("a", "b"))
    assert a.read_bytes() == b.read_bytes()
    assert json.loads((tmp_path / "a" / "timing.json").read_text())["wall_s"] > 0


@pytest.mark.parametrize(
    "argv",
    [
        ("plan", "ball-walker", "--step-time", "1e-300"),
        ("rollout", "ball-walker", "--step-time", "0.01", "--steps", "1"),
        ("floquet", "ball-walker", "--step-time", "1e-300"),
    ],
)
def test_a_ball_walker_step_shorter_than_the_minimum_is_refused_before_planning(capsys, argv):
    """A step time of 1e-300 s used to give a 'plan' whose failure showed only in MuJoCo's
    step 0 (the lump fell at t = 0.000 s)."""
    assert_user_error(capsys, *argv, says="at least 0.1 s")
