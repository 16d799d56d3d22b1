"""Run folders: scenario.json, result.json (the rollout JSON) and trace.npz, for re-rendering."""

from __future__ import annotations

import json
from pathlib import Path

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.sim.result import RolloutResult, Trace
from ballwalk_sim.sim.scenario import Scenario


def save_run(run_dir: Path, scenario: Scenario, result: RolloutResult) -> Path:
    """Write a run folder; returns it."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(run_dir / "scenario.json", scenario.to_dict())
    write_json_atomic(run_dir / "result.json", result.to_json())
    if result.trace is not None:
        result.trace.save(run_dir / "trace.npz")
    return run_dir


def load_run(run_dir: Path) -> tuple[Scenario, dict, Trace]:
    """Read a run folder saved by ``save_run``: scenario, result JSON and trace."""
    run_dir = Path(run_dir)
    try:
        scenario = Scenario.from_dict(json.loads((run_dir / "scenario.json").read_text()))
        result = json.loads((run_dir / "result.json").read_text())
    except FileNotFoundError as exc:
        raise BallwalkError(
            f"{run_dir} is not a run folder (missing {Path(exc.filename).name})"
        ) from None
    except json.JSONDecodeError as exc:
        raise BallwalkError(f"{run_dir}: corrupt run file ({exc})") from None
    trace_path = run_dir / "trace.npz"
    if not trace_path.is_file():
        raise BallwalkError(f"{run_dir} has no trace.npz (run with --out to record one)")
    return scenario, result, Trace.load(trace_path)
