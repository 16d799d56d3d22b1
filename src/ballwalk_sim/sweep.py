"""Robustness sweeps: many scenarios, one result file each, resumable, local pool or Ray.

``ballwalk sweep SPEC.toml [--executor local|ray] [--workers N] [--out DIR] [--resume]``

Output folder (summary and plots: sweep_summary.py)::

    sweep.json            the expanded case list (index, key, seed, axis coordinates)
    results/<key>.json    one file per finished scenario (atomic: temp file + rename); the
                          same scenario and seed give a byte-identical file
    timings.jsonl         one line per finished case: key, engine, wall_s (kept out of results)
    .sweep.lock           flock held while a sweep writes the folder ("pid N on host H")
    summary.csv / summary.parquet / summary.json   one row per case
    plots/*.png (+ .json)  success rate and steps survived vs each axis, 2-D success map
                           (basin of attraction), measured vs predicted Q-bar

Cases are grouped into batches; a batch runs in one worker process (``run_batch``), through
the lockstep batched MuJoCo path (``sim.batch``) where the walker has one that pays
(``sweep_records.auto_lockstep``) and the batch is large enough (``BATCH_MIN``), else case by
case; both give bit-identical step logs. For such a walker the default batch size is one
batch per worker (``default_batch_size``), so that the batches reach BATCH_MIN rows.
The driver writes each result as its batch returns, so killing the driver loses only the
batches in flight; ``--resume`` redoes exactly the cases without a valid result file.
A case that raises, diverges or falls is a recorded status, never a stopped sweep; a worker
process that dies is replaced and its batch retried (then recorded as an error).
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import socket
import time
from collections.abc import Iterable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ballwalk_sim import walkers
from ballwalk_sim.cli_common import format_table, print_json
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import to_jsonable, write_json_atomic
from ballwalk_sim.progress import progress
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.rundir import check_writable
from ballwalk_sim.sweep_executors import (
    Batch,
    check_reachable,
    execute_local,
    execute_ray,
    import_ray,
)
from ballwalk_sim.sweep_records import BATCH_MIN, Record, auto_lockstep, run_case
from ballwalk_sim.sweep_spec import MAX_CASES, SweepCase, SweepSpec, load_sweep_spec
from ballwalk_sim.sweep_summary import read_record, write_summary

# --- the output folder ----------------------------------------------------------------------


TIMINGS = "timings.jsonl"  # one line per finished case: key, engine, wall-clock measurements
LOCK = ".sweep.lock"
LOCKSTEP_MAX = 256  # rows per lockstep batch at most (the default batch size)


def check_out_dir(out_dir: Path) -> None:
    """One-line error, before anything is created, for an --out that is a file or cannot be
    written."""

    if out_dir.exists() and not out_dir.is_dir():
        raise BallwalkError(f"--out {out_dir} is a file, not a folder")
    check_writable(out_dir, "--out")


@contextmanager
def sweep_lock(out_dir: Path):
    """Hold an exclusive lock on the sweep folder (``.sweep.lock``, flock) while a sweep
    writes it; a second sweep on the same folder fails at once, naming the holder."""

    out_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(out_dir / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 256, 0).decode(errors="replace").strip() or "another process"
            raise BallwalkError(
                f"{out_dir} is in use by another sweep ({holder}); wait for it or choose "
                "another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on host {socket.gethostname()}\n".encode(), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)  # the holder's line goes with the lock
    finally:
        os.close(fd)  # releases the lock


def append_timing(out_dir: Path, key: str, engine: str | None, timing: Any) -> None:
    """One line of ``timings.jsonl`` (the driver alone writes it, under the folder lock)."""
    line = json.dumps(to_jsonable({"key": key, "engine": engine, **(timing or {})}))
    with open(Path(out_dir) / TIMINGS, "a") as fh:
        fh.write(line + "\n")


def results_dir(out_dir: Path) -> Path:
    return Path(out_dir) / "results"


def result_path(out_dir: Path, key: str) -> Path:
    return results_dir(out_dir) / f"{key}.json"


def clean_temp_files(out_dir: Path) -> int:
    """Remove temp files a killed writer left behind; returns how many."""
    n = 0
    folder = results_dir(out_dir)
    if folder.is_dir():
        for p in folder.glob(".*.tmp"):
            p.unlink(missing_ok=True)
            n += 1
    return n


def finished_keys(out_dir: Path, keys: Iterable[str]) -> set[str]:
    """Keys with a valid result file (a corrupt one is removed so that it is redone)."""
    done = set()
    for key in keys:
        path = result_path(out_dir, key)
        if not path.exists():
            continue
        if read_record(path) is None:
            path.unlink(missing_ok=True)
            continue
        done.add(key)
    return done


def _manifest(spec: SweepSpec, cases: list[SweepCase]) -> dict[str, Any]:
    return {
        "name": spec.name,
        "spec_hash": spec.spec_hash(),
        "walker": spec.base.walker,
        "axes": [
            {
                "name": a.name,
                "path": a.path,
                "relative": a.relative,
                "group": a.group,
                "values": list(a.values),
            }
            for a in spec.axes
        ],
        "seeds": spec.seeds,
        "compare": spec.compare,
        "cases": [
            {"index": c.index, "key": c.key, "seed": c.scenario.seed, "coords": c.coords}
            for c in cases
        ],
    }


def prepare_out_dir(
    out_dir: Path, spec: SweepSpec, cases: list[SweepCase], resume: bool
) -> set[str]:
    """Create or check the output folder; returns the keys already finished."""
    out_dir = Path(out_dir)
    manifest_path = out_dir / "sweep.json"
    if manifest_path.exists():
        try:
            old = json.loads(manifest_path.read_text())
        except ValueError:
            old = {}
        if old.get("spec_hash") != spec.spec_hash():
            raise BallwalkError(
                f"{out_dir} holds a different sweep (spec changed); choose another --out"
            )
        if not resume:
            raise BallwalkError(
                f"{out_dir} already holds this sweep; pass --resume to finish it "
                "or choose another --out"
            )
    elif resume and results_dir(out_dir).is_dir() and any(results_dir(out_dir).iterdir()):
        raise BallwalkError(f"{out_dir} has results but no sweep.json; choose another --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    results_dir(out_dir).mkdir(exist_ok=True)
    write_json_atomic(manifest_path, _manifest(spec, cases))
    clean_temp_files(out_dir)
    return finished_keys(out_dir, [c.key for c in cases])


# --- the sweep ------------------------------------------------------------------------------


@dataclass
class SweepOutcome:
    """What a finished sweep did."""

    out_dir: Path
    total: int
    skipped: int
    ran: int
    status_counts: dict[str, int]
    wall_s: float
    files: list[Path]


def default_batch_size(n: int, workers: int, lockstep: bool = False) -> int:
    """Cases per worker batch for n cases on ``workers`` workers.

    Case by case: enough batches to keep every worker busy and progress visible, at most 64
    per batch. Lockstep (engine 'auto' or 'batch' on a walker it steps in lockstep): one batch
    per worker, at most LOCKSTEP_MAX rows, and at least BATCH_MIN where there are that many
    cases (fewer, larger batches: the lockstep path pays per row of a batch, and 'auto' takes
    it only from BATCH_MIN rows).
    """
    workers = max(1, workers)
    if not lockstep:
        return max(1, min(64, math.ceil(n / (4 * workers))))
    per_worker = math.ceil(n / workers)
    return max(1, min(LOCKSTEP_MAX, max(per_worker, min(n, BATCH_MIN))))


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    *,
    executor: str = "local",
    workers: int | None = None,
    resume: bool = False,
    batch_size: int | None = None,
    engine: str = "auto",
    ray_address: str | None = None,
    show_progress: bool = True,
    plots: bool = True,
    threads: int = 1,
) -> SweepOutcome:
    """Run every unfinished case of ``spec`` into ``out_dir`` and write the summary.

    threads: MuJoCo batch threads per worker on the lockstep path (results do not depend on
    it; more than one pays only where cores outnumber ``workers``).
    """
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    cases = spec.expand()
    if executor not in ("local", "ray"):
        raise BallwalkError(f"unknown executor '{executor}' (local or ray)")
    if engine not in ("auto", "batch", "single"):
        raise BallwalkError(f"unknown engine '{engine}' (auto, batch or single)")
    for flag, value in (
        ("--workers", workers),
        ("--batch-size", batch_size),
        ("--threads", threads),
    ):
        if value is not None and value < 1:
            raise BallwalkError(f"{flag} must be >= 1, got {value}")
    workers = workers or os.cpu_count() or 1

    walkers.get(spec.base.walker)  # unknown walker: one-line error before any work
    if engine == "batch":
        for c in cases:
            why = batch_mod.unsupported(c.scenario)
            if why is not None:
                raise BallwalkError(f"{why} (use --engine auto or single)")
    if executor == "ray":  # no Ray, or an unreachable cluster: one line before the folder exists
        import_ray()
        address = ray_address or os.environ.get("RAY_ADDRESS")
        if address:
            check_reachable(address)
    check_out_dir(out_dir)
    with sweep_lock(out_dir):  # held while this process writes the folder
        done = prepare_out_dir(out_dir, spec, cases, resume)
        todo = [c for c in cases if c.key not in done]
        lockstep = batch_mod.unsupported(spec.base) is None and (
            engine == "batch" or (engine == "auto" and auto_lockstep(spec.base.walker))
        )
        size = batch_size or default_batch_size(len(todo), workers, lockstep)
        batches = [
            Batch(i, [c.scenario.to_dict() for c in todo[j : j + size]])
            for i, j in enumerate(range(0, len(todo), size))
        ]

        bar = progress(
            None,
            total=len(cases),
            initial=len(cases) - len(todo),
            desc=spec.name,
            unit="case",
            disable=not show_progress or None,
        )
        counts: dict[str, int] = {}
        written: set[str] = set()

        def on_records(records: list[Record]) -> None:
            for rec in records:
                timing = rec.pop("timing", None)
                write_json_atomic(result_path(out_dir, rec["key"]), rec)
                append_timing(out_dir, rec["key"], rec.get("engine"), timing)
                written.add(rec["key"])
                counts[rec["status"]] = counts.get(rec["status"], 0) + 1
            bar.update(len(records))

        try:
            if batches:
                if executor == "ray":
                    execute_ray(batches, workers, engine, on_records, ray_address, threads)
                else:
                    execute_local(batches, workers, engine, on_records, threads)
        finally:
            bar.close()
        clean_temp_files(out_dir)
        files = write_summary(out_dir, plots=plots)
    return SweepOutcome(
        out_dir,
        len(cases),
        len(cases) - len(todo),
        len(written),
        counts,
        time.perf_counter() - t0,
        files,
    )


# --- CLI ------------------------------------------------------------------------------------


def register_cli(top: argparse._SubParsersAction) -> None:
    """Add ``ballwalk sweep``."""
    p = top.add_parser("sweep", help="robustness sweep over a TOML spec (resumable)")
    p.add_argument("spec", type=Path, help="sweep spec TOML (see scripts/sweeps/)")
    p.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or Ray",
    )
    p.add_argument("--workers", type=int, default=None, help="processes / Ray CPUs (default: all)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: sweeps/NAME)")
    p.add_argument("--resume", action="store_true", help="skip cases already finished in --out")
    p.add_argument("--batch-size", type=int, default=None, help="cases per worker batch")
    p.add_argument(
        "--max-cases",
        type=int,
        default=MAX_CASES,
        help=f"refuse a spec that expands to more cases (default {MAX_CASES})",
    )
    p.add_argument(
        "--engine",
        choices=("auto", "batch", "single"),
        default="auto",
        help="lockstep batched MuJoCo (batch; auto: batches of >= 32 cases of a walker with "
        "a lockstep path that pays, one batch per worker; none of the shipped walkers' does "
        "now: sweep_records.AUTO_SINGLE) or one case at a time (single)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="MuJoCo batch threads per worker on the lockstep path (default 1)",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address (default: $RAY_ADDRESS, else a local instance)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument(
        "--replay",
        metavar="KEY",
        default=None,
        help="run one case of the spec alone (its result-file key, or a unique prefix) and "
        "print its rollout (with --json: the rollout JSON)",
    )
    p.add_argument("--json", action="store_true", help="print the outcome as one JSON object")
    p.set_defaults(handler=_cmd_sweep)


def _replay(spec: SweepSpec, key: str, as_json: bool) -> int:
    """Re-run one case of a sweep alone, as ``ballwalk rollout`` would."""

    cases = [c for c in spec.expand() if c.key.startswith(key)]
    if len(cases) != 1:
        raise BallwalkError(f"{len(cases)} cases of this sweep have a key starting '{key}'")
    case = cases[0]
    rec = run_case(case.scenario)
    if as_json:
        print_json(
            {
                "scenario": case.scenario.to_dict(),
                "coords": case.coords,
                "status": rec["status"],
                "message": rec["message"],
                **rec["summary"],
                "steps": rec["steps"],
            }
        )
        return 0
    print(f"case {case.index} {case.key} {case.coords}: {rec['status']} {rec['message']}".rstrip())
    print(f"scenario: {case.scenario.canonical_json()}")
    print(f"{len(rec['steps'])} steps; last: {rec['steps'][-1] if rec['steps'] else None}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:

    spec = load_sweep_spec(args.spec, args.max_cases)
    if args.replay:
        return _replay(spec, args.replay, args.json)
    out = args.out or Path("sweeps") / spec.name
    outcome = run_sweep(
        spec,
        out,
        executor=args.executor,
        workers=args.workers,
        resume=args.resume,
        batch_size=args.batch_size,
        engine=args.engine,
        ray_address=args.ray_address,
        plots=not args.no_plots,
        threads=args.threads,
    )
    summary = json.loads((out / "summary.json").read_text())
    if args.json:
        print_json(
            {
                "out": str(out),
                "total": outcome.total,
                "skipped": outcome.skipped,
                "ran": outcome.ran,
                "wall_s": outcome.wall_s,
                "status_counts": summary["status_counts"],
                "success_rate": summary["success_rate"],
                "files": [str(f) for f in outcome.files],
            }
        )
        return 0
    rows = [[k, v] for k, v in sorted(summary["status_counts"].items())]
    print(
        f"sweep {spec.name}: {outcome.total} cases ({outcome.skipped} already done, "
        f"{outcome.ran} run) in {outcome.wall_s:.1f} s -> {out}"
    )
    print(format_table(["status", "cases"], rows))
    if summary["success_rate"] is not None:
        print(f"success rate {summary['success_rate']:.3f}")
    return 0
