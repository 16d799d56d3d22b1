"""Sweeps: spec parsing, expansion, failing cases, determinism across paths, kill + resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))

import sweep_toy  # noqa: E402

from ballwalk_sim.errors import BallwalkError  # noqa: E402
from ballwalk_sim.jsonio import dumps  # noqa: E402
from ballwalk_sim.plots.style import FigureWarning  # noqa: E402
from ballwalk_sim.sim import batch as batch_mod  # noqa: E402
from ballwalk_sim.sim.scenario import Push, Scenario  # noqa: E402
from ballwalk_sim.sweep import read_record, run_sweep  # noqa: E402
from ballwalk_sim.sweep_records import run_batch  # noqa: E402
from ballwalk_sim.sweep_spec import load_sweep_spec, parse_sweep_spec  # noqa: E402
from ballwalk_sim.sweep_summary import axis_label, write_plots  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def _toy_walker():
    """The test-only toy walker is registered while this module's tests run, then removed
    (the rest of the suite, e.g. the validate report, must not see it)."""
    sweep_toy.register()
    yield
    sweep_toy.unregister()


TOY = sweep_toy.NAME


def spec_text(extra: str = "", base: str = "") -> str:
    return textwrap.dedent(f"""
        [sweep]
        name = "toy"
        seeds = 2
        [base]
        walker = "{TOY}"
        steps = 8
        noise_sigma = 0.3
        push = {{ step = 2, impulse = 0.0 }}
        {base}
        [[axes]]
        path = "push.impulse"
        values = [0.0, 0.2, 20.0]
        [[axes]]
        path = "init_perturbation.q0"
        range = [0.1, 0.3, 2]
        {extra}
    """)


def write_spec(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- spec parsing -----------------------------------------------------------------------------


def test_expansion_cross_zip_seeds_and_relative(tmp_path):
    spec = load_sweep_spec(write_spec(tmp_path, spec_text()))
    cases = spec.expand()
    assert len(cases) == 3 * 2 * 2
    assert len({c.key for c in cases}) == len(cases)
    assert {c.scenario.seed for c in cases} == {0, 1}
    assert cases[-1].scenario.push == Push(2, 20.0)
    assert cases[-1].scenario.init_perturbation == {"q0": 0.3}
    zipped = parse_sweep_spec(
        {
            "base": {"walker": TOY},
            "axes": [
                {"path": "noise_sigma", "values": [0.0, 0.5], "group": "g"},
                {"path": "options.period", "values": [0.05, 0.1], "group": "g"},
                {"path": "params.arm_mass", "values": [0.0, 0.3], "relative": True},
            ],
        }
    )
    cases = zipped.expand()
    assert len(cases) == 2 * 2
    assert [(c.scenario.noise_sigma, c.scenario.options["period"]) for c in cases[::2]] == [
        (0.0, 0.05),
        (0.5, 0.1),
    ]
    # relative: nominal from the MJCF (1 kg) times (1 + error); coordinates keep the error
    assert cases[1].scenario.params["arm_mass"] == pytest.approx(1.3)
    assert cases[1].coords["params.arm_mass"] == 0.3


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[base]\nsteps = 3\n", "needs walker"),
        ("[base]\nwalker = 'x'\nbogus = 1\n", "unknown scenario key"),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'options.a'\n", "exactly one of"),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'nope.a'\nvalues = [1]\n", "unknown path"),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'seed'\nvalues = [1]\n", "seeds"),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'noise_sigma'\nrange = [0, 1]\n", "range"),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'noise_sigma'\nvalues = ['a']\n", "finite"),
        (
            "[base]\nwalker = 'x'\n[[axes]]\npath = 'options.a'\nvalues = [1]\nrelative = true\n",
            "relative",
        ),
        (
            "[base]\nwalker = 'x'\n[[axes]]\npath = 'options.a'\nvalues = [1, 2]\ngroup = 'g'\n"
            "[[axes]]\npath = 'options.b'\nvalues = [1]\ngroup = 'g'\n",
            "different lengths",
        ),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'options.a'\nvalues = [1, 1]\n", "same scenario"),
        ("[base]\nwalker = 'x'\n[[axes]]\npath = 'push.impulse'\nvalues = [1]\n", "push"),
        ("[sweep]\nseeds = 0\n[base]\nwalker = 'x'\n", "seeds"),
        ("[sweep]\nmode = 1\n[base]\nwalker = 'x'\n", "unknown [sweep] key"),
        ("[base\nwalker = 'x'\n", "malformed TOML"),
        ("[base]\nwalker = 'x'\nsteps = -1\n", "steps"),
    ],
)
def test_spec_errors_are_one_line(tmp_path, text, message):
    with pytest.raises(BallwalkError) as exc:
        load_sweep_spec(write_spec(tmp_path, text))
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_cli_spec_error_exit_2_without_traceback(tmp_path):
    path = write_spec(tmp_path, "[base]\nwalker = 'rimless-wheel'\nnot_a_field = 2\n")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "ballwalk_sim.cli",
            "sweep",
            str(path),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    missing = subprocess.run(
        [sys.executable, "-m", "ballwalk_sim.cli", "sweep", str(tmp_path / "none.toml")],
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 2 and "not found" in missing.stderr


# --- running ----------------------------------------------------------------------------------


def test_failing_cases_are_recorded_and_do_not_stop_the_sweep(tmp_path):
    spec = parse_sweep_spec(
        {
            "sweep": {"name": "fail"},
            "base": {"walker": TOY, "steps": 5},
            "axes": [{"path": "options.mode", "values": ["fine", "raise", "diverge", "exit"]}],
        }
    )
    # map the label axis onto the toy's failure switches
    cases = spec.expand()
    cases[1] = cases[1].__class__(
        1,
        cases[1].scenario.with_(options={"mode": "raise", "raise_in": "factory"}),
        cases[1].coords,
    )
    cases[2] = cases[2].__class__(
        2, cases[2].scenario.with_(options={"mode": "diverge", "kp": -400.0}), cases[2].coords
    )
    cases[3] = cases[3].__class__(
        3, cases[3].scenario.with_(options={"mode": "exit", "exit_in": "factory"}), cases[3].coords
    )
    spec.expand = lambda: cases  # type: ignore[method-assign]
    out = run_sweep(
        spec, tmp_path / "out", workers=2, batch_size=1, show_progress=False, plots=False
    )
    recs = [read_record(tmp_path / "out" / "results" / f"{c.key}.json") for c in cases]
    assert [r["status"] for r in recs] == ["ok", "error", "fall", "error"]
    assert "toy failure requested" in recs[1]["message"]
    assert "worker process died" in recs[3]["message"]
    assert out.ran == 4


def _toy_scenarios() -> list[Scenario]:
    return [
        Scenario(
            TOY, steps=10, seed=s, noise_sigma=sig, push=Push(3, imp), init_perturbation={"q0": q0}
        )
        for s, sig, imp, q0 in [
            (0, 0.0, 0.0, 0.2),
            (1, 0.4, 0.1, 0.1),
            (7, 0.8, 0.5, 0.25),
            (3, 0.2, 20.0, 0.2),
        ]
    ]


def test_determinism_alone_batch_pool(tmp_path):
    scenarios = _toy_scenarios()
    alone = [batch_mod.run_single(s) for s in scenarios]
    batched = batch_mod.run_lockstep(scenarios[::-1], sweep_toy.vector_walker, nthread=2)[::-1]
    records = run_batch([s.to_dict() for s in scenarios])
    for a, b, r in zip(alone, batched, records):
        assert dumps(a.steps) == dumps(b.steps) == dumps(r["steps"])
        assert a.status == b.status == r["status"]
    assert alone[3].status == "fall" and alone[0].status == "ok"
    assert dumps(alone[1].steps) != dumps(alone[2].steps)
    # the local process pool, batches of two, shuffled order in the spec
    spec = parse_sweep_spec(
        {"base": {"walker": TOY, "steps": 10}, "axes": [{"path": "noise_sigma", "values": [0.0]}]}
    )
    cases = spec.expand()
    from ballwalk_sim.sweep_spec import SweepCase

    spec.expand = lambda: [
        SweepCase(i, s, {"noise_sigma": s.noise_sigma})  # type: ignore
        for i, s in enumerate(scenarios)
    ]
    assert cases  # the original expansion is fine; we substitute our scenarios
    run_sweep(spec, tmp_path / "pool", workers=2, batch_size=2, show_progress=False, plots=False)
    for s, a in zip(scenarios, alone):
        rec = read_record(tmp_path / "pool" / "results" / f"{s.key()}.json")
        assert dumps(rec["steps"]) == dumps(a.steps)


def test_noise_is_drawn_per_control_period_from_the_seed():
    s = Scenario(TOY, steps=3, seed=11, noise_sigma=0.7)
    noise = batch_mod._Noise([s, s.with_(seed=12)], nu=1)
    draws = np.array([noise.draw(np.array([0, 1]))[0, 0] for _ in range(batch_mod.NOISE_BLOCK + 5)])
    expected = 0.7 * np.random.default_rng(11).standard_normal(batch_mod.NOISE_BLOCK + 5)
    assert np.array_equal(draws, expected)


def test_summary_table_and_plots(tmp_path):
    spec = load_sweep_spec(write_spec(tmp_path, spec_text()))
    out = run_sweep(spec, tmp_path / "s", workers=2, show_progress=False)
    d = tmp_path / "s"
    summary = json.loads((d / "summary.json").read_text())
    assert summary["total"] == 12 and len(summary["rows"]) == 12
    rows = summary["rows"]
    big = [r for r in rows if r["push.impulse"] == 20.0]
    assert all(r["status"] == "fall" for r in big)  # a 20 N s kick topples the toy
    assert all(
        r["status"] == "ok" and r["steps_survived"] == 8 for r in rows if r["push.impulse"] == 0.0
    )
    pq = pytest.importorskip("pyarrow.parquet")

    table = pq.read_table(d / "summary.parquet")
    assert table.num_rows == 12 and "push.impulse" in table.column_names
    assert (d / "summary.csv").read_text().count("\n") == 13
    names = {p.name for p in out.files}
    assert {
        "success_vs_push_impulse.png",
        "success_vs_init_perturbation_q0.png",
        "map_push_impulse_x_init_perturbation_q0.png",
    } <= names
    plot_data = json.loads((d / "plots" / "success_vs_push_impulse.json").read_text())
    assert plot_data["success_rate"] == [1.0, 1.0, 0.0]
    with pytest.raises(BallwalkError, match="--resume"):
        run_sweep(spec, d, show_progress=False)
    again = run_sweep(spec, d, resume=True, show_progress=False, plots=False)
    assert again.ran == 0 and again.skipped == 12


# --- kill a sweep mid-way, then resume ----------------------------------------------------------

DRIVER = (
    "import sys; sys.path.insert(0, {tests!r}); import sweep_toy; sweep_toy.register(); "
    "from ballwalk_sim.cli import main; sys.exit(main(sys.argv[1:]))"
)


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry))
    return out


def _n_results(folder: Path) -> int:
    return len(list(folder.glob("*.json"))) if folder.is_dir() else 0


def _wait_for(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc and signals")
def test_kill_worker_then_driver_then_resume(tmp_path):
    spec_path = write_spec(
        tmp_path,
        textwrap.dedent(f"""
        [sweep]
        name = "kill"
        seeds = 6
        [base]
        walker = "{TOY}"
        steps = 6
        noise_sigma = 0.1
        options = {{ period = 0.4 }}
        [[axes]]
        path = "init_perturbation.q0"
        values = [0.05, 0.1, 0.15, 0.2, 0.25]
    """),
    )
    out = tmp_path / "out"
    results = out / "results"
    cmd = [
        sys.executable,
        "-c",
        DRIVER.format(tests=str(TESTS)),
        "sweep",
        str(spec_path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--batch-size",
        "1",
        "--engine",
        "single",
        "--no-plots",
    ]
    driver = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert _wait_for(lambda: _n_results(results) >= 3, 60), "sweep did not start"
        workers = _children(driver.pid)
        assert workers, "no worker processes found"
        os.kill(workers[0], signal.SIGKILL)  # a worker dies mid-sweep
        n_then = _n_results(results)
        assert _wait_for(lambda: _n_results(results) >= n_then + 3, 60), "pool not replaced"
        assert driver.poll() is None, "the driver must survive a dead worker"
        pool_after = _children(driver.pid)
        driver.send_signal(signal.SIGKILL)  # then the driver dies
        driver.wait(10)
        assert _wait_for(
            lambda: (
                not any(
                    Path(f"/proc/{p}").exists()
                    and "Z" not in Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[:1]
                    for p in pool_after
                )
            ),
            10,
        ), "workers outlived driver"
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait(10)
    manifest = json.loads((out / "sweep.json").read_text())
    keys = [c["key"] for c in manifest["cases"]]
    finished = {p.stem for p in results.glob("*.json")}
    assert 0 < len(finished) < len(keys), "kill the sweep mid-way"
    assert all(read_record(results / f"{k}.json") is not None for k in finished)
    resumed = subprocess.run(
        [*cmd, "--resume", "--json"], capture_output=True, text=True, timeout=120
    )
    assert resumed.returncode == 0, resumed.stderr
    outcome = json.loads(resumed.stdout)
    assert outcome["skipped"] == len(finished)
    assert outcome["ran"] == len(keys) - len(finished)  # only the unfinished cases
    files = sorted(p.name for p in results.iterdir())
    assert files == sorted(f"{k}.json" for k in keys)  # each case exactly once, no temp file
    assert all(read_record(results / f"{k}.json")["status"] == "ok" for k in keys)
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(r["key"] for r in summary["rows"]) == sorted(keys)
    # an interrupted, resumed sweep gives the same numbers as a case run alone
    s = Scenario.from_dict(read_record(results / f"{keys[-1]}.json")["scenario"])
    assert dumps(read_record(results / f"{keys[-1]}.json")["steps"]) == dumps(
        batch_mod.run_single(s).steps
    )


def test_replay_one_case_reproduces_its_result_file(tmp_path, capsys):
    from ballwalk_sim.cli import main

    path = write_spec(tmp_path, spec_text())
    spec = load_sweep_spec(path)
    run_sweep(spec, tmp_path / "s", workers=1, show_progress=False, plots=False)
    case = spec.expand()[7]
    assert main(["sweep", str(path), "--replay", case.key[:10], "--json"]) == 0
    replay = json.loads(capsys.readouterr().out)
    rec = read_record(tmp_path / "s" / "results" / f"{case.key}.json")
    assert replay["status"] == rec["status"]
    assert dumps(replay["steps"]) == dumps(rec["steps"])
    assert main(["sweep", str(path), "--replay", "zz"]) == 2  # no such case: one-line error


def test_sweep_axes_carry_units():
    """Each axis of the shipped specs is labelled with its SI unit (walker parameters from the
    walker's table), so the sweep figures raise no FigureWarning for a missing unit."""
    assert axis_label("ball-walker", {"name": "m2", "path": "params.m2"}) == "m2 (kg)"
    assert axis_label("ball-walker", {"name": "sigma", "path": "noise_sigma"}) == "sigma (N m)"
    assert axis_label("biped", {"name": "push.impulse", "path": "push.impulse"}) == (
        "push.impulse (N s)"
    )
    rel = {"name": "m2", "path": "params.m2", "relative": True}
    assert axis_label("ball-walker", rel) == "m2 (x nominal)"
    assert axis_label("toy", {"name": "q0", "path": "init_perturbation.q0"}) == "q0"


def test_rimless_sweep_figures_have_units(tmp_path):
    manifest = {
        "name": "basin",
        "walker": "rimless-wheel",
        "axes": [
            {"name": "tset", "path": "options.tset"},
            {"name": "dv", "path": "init_perturbation.dv_plus"},
        ],
    }
    rows = [
        {"tset": t, "dv": dv, "success": dv < 0.2, "steps_survived": 10 if dv < 0.2 else 3}
        for t in (0.6, 0.7)
        for dv in (0.0, 0.1, 0.3)
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error", FigureWarning)
        files = write_plots(tmp_path, manifest, rows)
    assert {p.name for p in files} >= {"success_vs_tset.png", "map_tset_x_dv.png"}


def test_auto_engine_takes_a_lockstep_path_registered_at_run_time():
    """'auto' looks the walker up in sim.batch.BATCH_WALKERS when it runs: a walker whose
    lockstep path is registered later gets it; one in AUTO_SINGLE or without a path does not."""
    from ballwalk_sim import sweep_records

    assert sweep_records.auto_lockstep(sweep_toy.NAME)
    factory = batch_mod.BATCH_WALKERS.pop(sweep_toy.NAME)
    try:
        assert not sweep_records.auto_lockstep(sweep_toy.NAME)
    finally:
        batch_mod.register(sweep_toy.NAME, factory)
    assert sweep_records.auto_lockstep(sweep_toy.NAME)
    for walker in sweep_records.AUTO_SINGLE:
        assert not sweep_records.auto_lockstep(walker)


def test_default_batch_size_reaches_the_lockstep_minimum():
    """For a lockstep walker the default batches are one per worker and at least BATCH_MIN
    rows where there are that many cases, so that 'auto' takes the lockstep path."""
    from ballwalk_sim.sweep import LOCKSTEP_MAX, default_batch_size
    from ballwalk_sim.sweep_records import BATCH_MIN

    assert default_batch_size(168, 2) == 21  # case by case: 4 batches per worker
    assert default_batch_size(168, 2, lockstep=True) == 84
    assert default_batch_size(60, 2, lockstep=True) == BATCH_MIN
    assert default_batch_size(10, 2, lockstep=True) == 10
    assert default_batch_size(10_000, 2, lockstep=True) == LOCKSTEP_MAX


def test_auto_sweep_of_a_lockstep_walker_runs_in_lockstep(tmp_path):
    """A sweep with the default engine and batch size puts a lockstep walker's cases on the
    lockstep path, with the same results as case by case."""
    from ballwalk_sim.sweep_records import BATCH_MIN

    spec = parse_sweep_spec(
        {
            "base": {"walker": sweep_toy.NAME, "steps": 3},
            "axes": [{"path": "noise_sigma", "values": [0.01 * i for i in range(BATCH_MIN)]}],
        }
    )
    engines = {}
    for engine in ("auto", "single"):
        out = run_sweep(spec, tmp_path / engine, workers=1, engine=engine, show_progress=False,
                        plots=False)  # fmt: skip
        recs = [read_record(p) for p in sorted((out.out_dir / "results").glob("*.json"))]
        engines[engine] = recs
    assert {r["engine"] for r in engines["auto"]} == {"batch"}
    assert {r["engine"] for r in engines["single"]} == {"single"}
    for a, s in zip(engines["auto"], engines["single"]):
        assert (a["status"], dumps(a["summary"]), dumps(a["steps"])) == (
            s["status"],
            dumps(s["summary"]),
            dumps(s["steps"]),
        )
