"""Run folders: scenario.json, result.json (the rollout JSON), timing.json and trace.npz.

A run folder holds exactly one run: it is built whole in a temporary sibling folder and renamed
into place, so a reused ``--out`` never mixes two runs and a killed writer leaves the old folder
(or none), never half of each. A folder that holds anything but run files is never replaced.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import DIR_MODE, write_json_atomic
from ballwalk_sim.sim.result import RolloutResult, Trace
from ballwalk_sim.sim.scenario import Scenario

RUN_FILES = ("scenario.json", "result.json", "timing.json", "trace.npz")
# what a user may have added to a run folder (renders of that run): replaced with the run
RENDER_SUFFIXES = (".webm", ".mp4", ".gif", ".png")


def _is_run_file(path: Path) -> bool:
    return path.is_file() and (path.name in RUN_FILES or path.suffix.lower() in RENDER_SUFFIXES)


def check_run_dir_target(run_dir: Path) -> None:
    """Refuse, before anything runs, an ``--out`` that cannot become a run folder: a file, a
    folder holding other things than a run's files, or a place that cannot be written."""
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise BallwalkError(f"--out {run_dir} is a file, not a folder")
    if run_dir.is_dir():
        others = [p.name for p in run_dir.iterdir() if not _is_run_file(p)]
        if others:
            raise BallwalkError(
                f"--out {run_dir} holds other files than a run folder's ({', '.join(others[:3])}"
                f"{', ...' if len(others) > 3 else ''}); choose another --out"
            )
    check_writable(run_dir.parent if not run_dir.is_dir() else run_dir, "--out", run_dir)


def check_writable(folder: Path, flag: str, target: Path | None = None) -> None:
    """One-line error unless files can be created in ``folder`` (or, where it does not exist
    yet, in its nearest existing ancestor, which must be a folder). Creates nothing."""
    target = target if target is not None else folder
    probe = Path(os.path.abspath(folder))
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise BallwalkError(f"{flag} {target}: {probe} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".ballwalk-probe-", dir=probe)
    except OSError as exc:
        raise BallwalkError(f"{flag} {target}: cannot write in {probe} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(tmp)


def save_run(run_dir: Path, scenario: Scenario, result: RolloutResult) -> Path:
    """Write a run folder whole (temp folder, then rename); returns it."""
    run_dir = Path(run_dir)
    check_run_dir_target(run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{run_dir.name}.", suffix=".tmp", dir=run_dir.parent))
    try:
        write_json_atomic(tmp / "scenario.json", scenario.to_dict())
        write_json_atomic(tmp / "result.json", result.to_json())
        write_json_atomic(tmp / "timing.json", result.timing_json())
        if result.trace is not None:
            result.trace.save(tmp / "trace.npz")
        os.chmod(tmp, DIR_MODE)  # mkdtemp makes 0700
        _replace_dir(tmp, run_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return run_dir


def _replace_dir(new: Path, run_dir: Path) -> None:
    """Rename ``new`` to ``run_dir``; an existing run folder there is moved aside first and
    removed after (rename is atomic; the window between the two renames has no folder)."""
    if not run_dir.exists():
        os.rename(new, run_dir)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{run_dir.name}.", suffix=".old", dir=run_dir.parent))
    os.rmdir(old)
    os.rename(run_dir, old)
    try:
        os.rename(new, run_dir)
    except BaseException:
        os.rename(old, run_dir)
        raise
    shutil.rmtree(old, ignore_errors=True)


def load_run(run_dir: Path) -> tuple[Scenario, dict, Trace]:
    """Read a run folder saved by ``save_run``: scenario, result JSON and trace."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        what = "does not exist" if not run_dir.exists() else "is a file"
        raise BallwalkError(f"{run_dir} is not a run folder (it {what})")
    try:
        scenario = Scenario.from_dict(json.loads((run_dir / "scenario.json").read_text()))
        result = json.loads((run_dir / "result.json").read_text())
    except FileNotFoundError as exc:
        raise BallwalkError(
            f"{run_dir} is not a run folder (missing {Path(exc.filename).name})"
        ) from None
    except (ValueError, TypeError, AttributeError) as exc:  # JSON, UTF-8, or not a mapping
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise BallwalkError(f"{run_dir}: corrupt run file ({first})") from None
    except OSError as exc:
        raise BallwalkError(f"{run_dir}: cannot read the run ({exc.strerror})") from None
    if not isinstance(result, dict):
        raise BallwalkError(f"{run_dir}: corrupt run file (result.json is not an object)")
    trace_path = run_dir / "trace.npz"
    if not trace_path.is_file():
        raise BallwalkError(f"{run_dir} has no trace.npz (run with --out to record one)")
    return scenario, result, Trace.load(trace_path)
