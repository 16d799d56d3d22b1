"""Fuzz test of the CLI (issue 13): hypothesis over the argument space and over sweep specs.

Every input must end in exit 0 with a recorded status, or exit 2 with one line on stderr; never
a traceback, never "internal error"; on exit 2 nothing in the working folder changed; a run
folder written by a successful rollout holds only that run's files. ``main()`` is called
in-process with tiny runs (--steps 1-2, sweeps of at most 4 cases); the examples are drawn
deterministically (``derandomize``), so CI runs the same ones each time, bounded by
``max_examples`` (``BALLWALK_FUZZ_EXAMPLES``, default 60 per test; ``BALLWALK_FUZZ_RANDOM=1``
draws new examples each run, for hunting).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ballwalk_sim.cli import main
from ballwalk_sim.resources import model_path
from ballwalk_sim.sim.result import OK, STATUSES, RolloutResult, Trace
from ballwalk_sim.sim.rundir import save_run
from ballwalk_sim.sim.scenario import Scenario

pytestmark = pytest.mark.slow

NUMBERS = ["0", "1", "2", "-1", "0.5", "0.7", "nan", "inf", "-inf", "1e300", "-1e300", "1e-300"]
NUMBERS += ["abc", ""]
PARAMS = {
    "rimless-wheel": ["hub_mass", "leg_length", "slope", "timestep", "friction", "foot_radius"],
    "biped": ["slope", "timestep", "gravity", "friction"],
    "ball-walker": ["m2", "I2", "r0", "timestep", "friction"],
}
PLACES = ["new", "file", "under_file", "foreign", "run", "corrupt_run"]
STATS = {"runs": 0, "exit_0": 0, "exit_2": 0, "seconds": 0.0}


class Workspace:
    """A fresh folder per example with the files the arguments may point at."""

    def __init__(self, root: Path) -> None:
        self.root = root
        (root / "file").write_text("a plain file\n")
        (root / "foreign").mkdir()
        (root / "foreign" / "notes.txt").write_text("mine\n")
        (root / "binary.toml").write_bytes(bytes(range(256)))
        (root / "garbage.toml").write_text("[[[ not toml")
        (root / "garbage.xml").write_text("<mujoco><worldbody><body")
        text = model_path("rimless_wheel_torso.xml").read_text()
        a, b = text.index("<actuator>"), text.index("</actuator>") + len("</actuator>")
        (root / "no_actuator.xml").write_text(text[:a] + text[b:])
        trace = Trace(np.linspace(0, 0.2, 7), np.zeros((7, 4)), np.zeros(7, dtype=int))
        result = RolloutResult("rimless-wheel", OK, "", [], {}, trace)
        for name in ("run", "corrupt_run"):
            save_run(root / name, Scenario("rimless-wheel", steps=1), result)
        (root / "corrupt_run" / "trace.npz").write_bytes(b"PK\x03\x04 truncated")
        for p in root.rglob("*"):  # everything here predates the command
            os.utime(p, (1e9, 1e9))

    def place(self, name: str) -> Path:
        return self.root / {"under_file": "file/sub"}.get(name, name)

    def snapshot(self) -> dict[str, bytes]:
        return {
            str(p.relative_to(self.root)): p.read_bytes() if p.is_file() else b"<dir>"
            for p in sorted(self.root.rglob("*"))
        }


# --- argument strategies ----------------------------------------------------------------------


def flag(name: str, values) -> st.SearchStrategy[list[str]]:
    """``[]`` (3 times in 4, so that many examples get through to a run) or ``[name, value]``."""
    absent = st.just([])
    return st.one_of(absent, absent, absent, st.sampled_from(values).map(lambda v: [name, v]))


def params(walker: str) -> st.SearchStrategy[list[str]]:
    one = st.tuples(st.sampled_from([*PARAMS[walker], "bogus"]), st.sampled_from(NUMBERS))
    return st.one_of(st.just([]), st.lists(one, max_size=2)).map(
        lambda items: [a for n, v in items for a in ("--param", f"{n}={v}")]
    )


def models_and_controllers() -> st.SearchStrategy[list[str]]:
    model = flag(
        "--model", ["@garbage.xml", "@no_actuator.xml", "@missing.xml", "semicircular_biped.xml"]
    )
    controller = flag(
        "--controller",
        ["@binary.toml", "@garbage.toml", "@missing.toml", "semicircular_biped_output_following"],
    )
    # mostly neither: a bad one ends the command before anything runs
    return st.one_of(*[st.just([])] * 6, model, controller)


def out_flag(places=PLACES) -> st.SearchStrategy[list[str]]:
    return flag("--out", [f"@{p}" for p in places])


@st.composite
def rollout_args(draw) -> list[str]:
    walker = draw(st.sampled_from(["rimless-wheel"] * 3 + ["biped"] * 3 + ["ball-walker"]))
    argv = ["rollout", walker]
    argv += draw(flag("--steps", ["1", "1", "1", "2", "0", "-1", "x"]))
    if "--steps" not in argv:
        argv += ["--steps", "1"]
    argv += draw(flag("--seed", ["0", "1", "-1", "x"]))
    argv += draw(flag("--noise", NUMBERS))
    argv += draw(flag("--push", ["0:0.5", "1:1e300", "0:inf", "0:nan", "-1:1", "5:1", "x", "0:"]))
    argv += draw(params(walker))
    argv += draw(models_and_controllers())
    argv += draw(out_flag())
    video = flag("--video", ["@v.mp4", "@v.txt", "@file/v.mp4"])
    argv += draw(st.one_of(*[st.just([])] * 6, video))  # rarely: a video takes seconds
    argv += draw(st.sampled_from([[], ["--json"]]))
    if walker == "ball-walker":
        argv += ["--starts", draw(st.sampled_from(["2", "2", "0", "-1"]))]
        argv += draw(st.sampled_from([["--linear"], ["--linear"], []]))
        argv += draw(flag("--speed", ["0.2", "0", "-0.2", "nan", "inf", "abc"]))
        argv += draw(flag("--swing", ["kinematic", "contact", "bogus"]))
        argv += draw(st.sampled_from([[], ["--no-reset"], ["--bounded", "--unbounded"]]))
    else:
        argv += draw(flag("--tset", ["0.7", "0.6", "0", "-1", "nan", "inf", "1e300", "3", "x"]))
        argv += draw(st.sampled_from([[], [], ["--passive"]]))
    return argv


@st.composite
def other_args(draw) -> list[str]:
    kind = draw(st.sampled_from(["stability", "stability", "plan", "render", "render", "validate"]))
    if kind == "stability":
        walker = draw(st.sampled_from(["rimless-wheel", "biped"]))
        ranges = ["0.7", "0.6:0.8:2", "0.8:0.6:2", "0:1:0", "nan", "1e300", "x", "0.5:1:100000"]
        argv = ["stability", walker, "--tset", draw(st.sampled_from(ranges))]
        argv += draw(params(walker)) + draw(models_and_controllers())
        argv += draw(out_flag(["new", "file", "under_file", "foreign"]))
        return argv + draw(st.sampled_from([[], ["--json"]]))
    if kind == "plan":
        argv = ["plan", "ball-walker", "--starts", draw(st.sampled_from(["1", "2", "0", "-1"]))]
        argv += draw(flag("--speed", ["0.2", "0.4", "0", "nan", "abc", "1e300"]))
        argv += draw(flag("--step-time", ["0.5", "0", "nan", "-1"]))
        argv += draw(flag("--workers", ["1", "0", "-3"]))
        argv += draw(flag("--seed", ["0", "-1"]))
        argv += draw(st.sampled_from([[], ["--unbounded"]])) + draw(params("ball-walker"))
        argv += draw(out_flag(["new", "file", "under_file"]))
        return argv + draw(st.sampled_from([[], ["--json"]]))
    if kind == "render":
        argv = ["render", "@" + draw(st.sampled_from([*PLACES, "missing"])), "--max-seconds", "0.1"]
        argv += draw(flag("--width", ["64", "0", "-5", "100000", "x"]))
        argv += draw(flag("--fps", ["10", "0", "nan", "-1"]))
        argv += draw(flag("--speed", ["1", "0", "inf"]))
        return argv + draw(flag("--out", ["@v.mp4", "@v.txt", "@file/v.mp4"]))
    # validate: only inputs that end before any walker runs (a full run takes minutes)
    argv = ["validate", "--quick", "--no-video"]
    if draw(st.booleans()):
        return [*argv, "--walker", draw(st.sampled_from(["foo", "", "ball"])), *draw(out_flag())]
    out = draw(st.sampled_from(["@file", "@file/x"]))
    return [*argv, "--walker", "rimless-wheel", "--out", out]


# --- sweep specs ---------------------------------------------------------------------------------


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


VALUES = st.sampled_from(
    [0.0, 0.1, 0.7, 0.6, 0.7, -1.0, 1e300, float("nan"), float("inf"), 1, 2, -1, True, "x"]
)
AXIS_PATHS = [
    "options.tset",
    "options.passive",
    "options.tsett",
    "params.hub_mass",
    "params.slope",
    "params.bogus",
    "init_perturbation.dv_plus",
    "init_perturbation.typo",
    "controller_overrides.tset",
    "controller_overrides.kpp",
    "noise_sigma",
    "steps",
    "push.step",
    "push.impulse",
    "seed",
    "bogus",
]


@st.composite
def sweep_spec(draw) -> str:
    base = {"walker": draw(st.sampled_from(["rimless-wheel"] * 4 + ["biped", "nobody", 3]))}
    base["steps"] = draw(st.sampled_from([1, 1, 2, 0, -1, "x"]))
    for key, values in (
        ("options", st.dictionaries(st.sampled_from(["tset", "passive", "tsett"]), VALUES)),
        ("params", st.dictionaries(st.sampled_from(["hub_mass", "bogus"]), VALUES, max_size=1)),
        ("push", st.sampled_from([{"step": 0, "impulse": 0.1}, {"step": 9, "impulse": 0.1}])),
        ("noise_sigma", VALUES),
    ):
        if draw(st.sampled_from([False, False, True])):
            base[key] = draw(values)
    lines = ["[sweep]", 'name = "fuzz"']
    if draw(st.booleans()):
        seeds = draw(st.sampled_from([1, 2, 0, -1, [0, 1], [-1], 10**9]))
        lines.append(f"seeds = {toml_value(seeds)}")
    lines += ["[base]"] + [f"{k} = {toml_value(v)}" for k, v in base.items()]
    good = ["options.tset", "init_perturbation.dv_plus", "noise_sigma", "params.hub_mass"]
    paths = st.one_of(st.sampled_from(good), st.sampled_from(AXIS_PATHS))
    for path in draw(st.lists(paths, max_size=2, unique=True)):
        lines += ["[[axes]]", f'path = "{path}"']
        if draw(st.booleans()):
            lines.append(f"values = {toml_value(draw(st.lists(VALUES, min_size=1, max_size=2)))}")
        else:
            ranges = [[0.6, 0.8, 2], [0, 1, 10**12], [0.8, 0.6, 2], [0, 1, 0]]
            lines.append(f"range = {toml_value(draw(st.sampled_from(ranges)))}")
    return "\n".join(lines) + "\n"


@st.composite
def sweep_args(draw) -> tuple[list[str], str]:
    argv = ["sweep", "@spec.toml", "--workers", "1", "--no-plots", "--max-cases", "4"]
    argv += draw(out_flag(["new", "new", "new", "file", "under_file", "foreign"]))
    argv += draw(flag("--batch-size", ["1", "0"])) + draw(flag("--threads", ["1", "0"]))
    argv += draw(flag("--engine", ["single", "batch", "auto"]))
    argv += draw(st.sampled_from([[], [], ["--resume"], ["--json"]]))
    return argv, draw(sweep_spec())


# --- the check ---------------------------------------------------------------------------------


def run_and_check(argv: list[str], capsys, spec: str | None = None) -> None:
    with tempfile.TemporaryDirectory(prefix="ballwalk-fuzz-") as tmp:
        ws = Workspace(Path(tmp))
        if spec is not None:
            (ws.root / "spec.toml").write_text(spec)
            os.utime(ws.root / "spec.toml", (1e9, 1e9))
        args = [str(ws.place(a[1:])) if a.startswith("@") else a for a in argv]
        if "--out" not in args and argv[0] == "sweep":
            args += ["--out", str(ws.root / "sweep_default")]
        before = ws.snapshot()
        capsys.readouterr()
        t0 = time.perf_counter()
        try:
            code = main(args)
        except SystemExit as exc:  # argparse
            code = exc.code
        STATS["seconds"] += time.perf_counter() - t0
        STATS["runs"] += 1
        out, err = capsys.readouterr()
        shown = f"{args}\nstdout: {out[-500:]}\nstderr: {err[-2000:]}"
        assert code in (0, 2), shown
        assert "Traceback" not in err and "internal error" not in err, shown
        if code == 2:
            STATS["exit_2"] += 1
            lines = err.strip().splitlines()
            assert len(lines) == 1 and "error:" in lines[0], shown
            assert ws.snapshot() == before, f"exit 2 but the folder changed\n{shown}"
            return
        STATS["exit_0"] += 1
        if "--json" in args and args[0] == "rollout":
            assert json.loads(out)["status"] in STATUSES, shown
        if args[0] == "rollout" and "--out" in args:
            run = Path(args[args.index("--out") + 1])
            for p in run.iterdir():  # no file left from the run that was there before
                assert p.stat().st_mtime > 1e9 + 1, f"{p.name} is from another run\n{shown}"
            scenario = json.loads((run / "scenario.json").read_text())
            assert scenario["walker"] == args[1] and scenario["steps"] == int(
                args[args.index("--steps") + 1]
            ), shown
        if args[0] == "sweep":
            folder = Path(args[args.index("--out") + 1])
            summary = json.loads((folder / "summary.json").read_text())
            assert all(r["status"] in STATUSES for r in summary["rows"]), shown
            assert summary["total"] == len(list((folder / "results").iterdir())), shown


FUZZ = settings(
    max_examples=int(os.environ.get("BALLWALK_FUZZ_EXAMPLES", "60")),
    deadline=None,
    derandomize=os.environ.get("BALLWALK_FUZZ_RANDOM") != "1",  # 1: new examples each run
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@FUZZ
@given(argv=st.one_of(rollout_args(), other_args()))
def test_fuzz_cli_arguments(argv, capsys):
    run_and_check(argv, capsys)


@FUZZ
@given(case=sweep_args())
def test_fuzz_sweep_specs(case, capsys):
    argv, spec = case
    run_and_check(argv, capsys, spec)


def test_fuzz_report():
    """Prints how many inputs the two fuzz tests ran and their wall time (run with -s)."""
    print(
        f"\nfuzz: {STATS['runs']} CLI runs ({STATS['exit_0']} exit 0, {STATS['exit_2']} "
        f"exit 2) in {STATS['seconds']:.1f} s"
    )
