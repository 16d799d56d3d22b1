"""Sweep executors: batches of scenario dicts run on a local process pool or as Ray tasks,
each batch's records handed to a callback as it returns; a dead worker is retried, then
recorded as an error."""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import ERROR
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.sweep_records import Record, error_record, run_batch

MAX_ATTEMPTS = 3  # tries per Ray task when its worker process dies


def _worker_init() -> None:
    """Pool worker set-up: die with the driver (Linux), leave Ctrl-C to the driver."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
            if os.getppid() == 1:  # the driver died before prctl
                os._exit(1)
        except OSError:
            pass


# --- executors (thin adapters) --------------------------------------------------------------


@dataclass
class Batch:
    """A unit of work: scenario dicts run together in one worker."""

    index: int
    scenarios: list[dict[str, Any]]
    attempts: int = 0


OnRecords = Callable[[list[Record]], None]


def _dead_worker_records(batch: Batch, why: str) -> list[Record]:
    return [
        error_record(
            Scenario.from_dict(d),
            ERROR,
            f"worker process died ({why}); {batch.attempts} attempts",
            engine="pool",
        )
        for d in batch.scenarios
    ]


def execute_local(
    batches: list[Batch], workers: int, engine: str, on_records: OnRecords, threads: int = 1
) -> None:
    """Run batches on a local process pool.

    A dead worker breaks the pool: the pool is replaced and the unfinished batches rerun; a
    batch caught in two breaks is rerun alone, and recorded as an error if it breaks even then.
    """
    pending = list(batches)
    while pending:
        broken = _run_pool(pending, workers, engine, on_records, threads)
        for b in broken:
            b.attempts += 1
        pending = [b for b in broken if b.attempts < 2]
        for b in broken:
            if b.attempts >= 2 and _run_pool([b], 1, engine, on_records, threads):
                b.attempts += 1
                on_records(_dead_worker_records(b, "it died again when run alone"))


def _run_pool(
    batches: list[Batch], workers: int, engine: str, on_records: OnRecords, threads: int = 1
) -> list[Batch]:
    """One process pool over ``batches``; returns the batches lost to a broken pool."""

    ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(batches)), mp_context=ctx, initializer=_worker_init
    )
    broken: list[Batch] = []
    try:
        futures = {pool.submit(run_batch, b.scenarios, engine, threads): b for b in batches}
        waiting = set(futures)
        while waiting:
            done, waiting = wait(waiting, return_when=FIRST_COMPLETED)
            for fut in done:
                batch = futures[fut]
                try:
                    records = fut.result()
                except BrokenProcessPool:
                    broken.append(batch)
                    continue
                except Exception as exc:  # run_batch itself failed: record, go on
                    msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
                    records = [
                        error_record(Scenario.from_dict(d), ERROR, msg) for d in batch.scenarios
                    ]
                on_records(records)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return sorted(broken, key=lambda b: b.index)


def execute_ray(
    batches: list[Batch],
    workers: int | None,
    engine: str,
    on_records: OnRecords,
    address: str | None = None,
    threads: int = 1,
) -> None:
    """Run batches as Ray tasks: ``ray.init(address)`` from the option or RAY_ADDRESS, else a
    local instance with ``workers`` CPUs. Reuses a Ray session the caller already started."""
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS") or None
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            check_reachable(address)
        try:
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=workers, **kwargs)
        except Exception as exc:
            raise BallwalkError(
                f"cannot start/connect Ray ({address or 'local'}): "
                f"{str(exc).splitlines()[0] if str(exc) else exc}"
            ) from None
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1)(run_batch)
        refs = {remote.remote(b.scenarios, engine, threads): b for b in batches}
        waiting = list(refs)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1)
            for ref in done:
                batch = refs[ref]
                try:
                    records = ray.get(ref)
                except Exception as exc:  # worker crash after retries, or a task error
                    batch.attempts = MAX_ATTEMPTS
                    msg = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                    records = [
                        error_record(
                            Scenario.from_dict(d), ERROR, f"ray task failed: {msg}", engine="ray"
                        )
                        for d in batch.scenarios
                    ]
                on_records(records)
    finally:
        if started:
            ray.shutdown()


def import_ray():
    try:
        import ray  # optional dependency (the 'ray' extra): imported only for --executor ray
    except ImportError:
        raise BallwalkError("--executor ray needs Ray (pip install 'ballwalk-sim[ray]')") from None
    return ray


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast with one line if a Ray HOST:PORT (or ray://HOST:PORT) does not answer
    (ray.init itself keeps retrying for minutes)."""

    if address == "auto" or address.startswith("local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as exc:
        raise BallwalkError(f"cannot reach Ray at {address}: {exc.strerror or exc}") from None
