"""Behaviour pin: each walker's seeded rollout JSON equals its golden step log in tests/golden/.

The golden files are written by `python scripts/make_golden_logs.py` (never by hand). Every
number is compared at the relative / absolute tolerance stated there (RTOL = 1e-6, ATOL = 1e-9);
strings, booleans, None and the structure (keys, list lengths) must be equal. The wall-clock
timings are not part of the logs. A golden file also records the MuJoCo version that wrote it,
so a failure after a MuJoCo upgrade says so.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import mujoco
import pytest

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "make_golden_logs.py"
_spec = importlib.util.spec_from_file_location("make_golden_logs", _SCRIPT)
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)


def differences(expected: Any, actual: Any, rtol: float, atol: float, path: str = "") -> list[str]:
    """Every place where ``actual`` differs from ``expected`` (numbers within rtol/atol agree)."""
    where = path or "<root>"
    if isinstance(expected, bool) or isinstance(actual, bool) or expected is None:
        return (
            []
            if expected == actual and type(expected) is type(actual)
            else [f"{where}: expected {expected!r}, got {actual!r}"]
        )
    if isinstance(expected, int | float) and isinstance(actual, int | float):
        if math.isclose(actual, expected, rel_tol=rtol, abs_tol=atol):
            return []
        return [f"{where}: expected {expected!r}, got {actual!r} (diff {actual - expected:.3g})"]
    if isinstance(expected, dict) and isinstance(actual, dict):
        out = []
        if set(expected) != set(actual):
            missing, extra = (
                sorted(set(expected) - set(actual)),
                sorted(set(actual) - set(expected)),
            )
            out.append(f"{where}: keys missing {missing}, unexpected {extra}")
        for key in expected.keys() & actual.keys():
            out += differences(expected[key], actual[key], rtol, atol, f"{path}.{key}")
        return out
    if isinstance(expected, list) and isinstance(actual, list):
        if len(expected) != len(actual):
            return [f"{where}: expected {len(expected)} items, got {len(actual)}"]
        out = []
        for i, (e, a) in enumerate(zip(expected, actual)):
            out += differences(e, a, rtol, atol, f"{path}[{i}]")
        return out
    return [] if expected == actual else [f"{where}: expected {expected!r}, got {actual!r}"]


def test_differences_detects_a_change_beyond_tolerance() -> None:
    base = {"a": [1.0, 2.0], "s": "ok", "n": None, "b": True}
    assert differences(base, {"a": [1.0, 2.0 * (1 + 1e-8)], "s": "ok", "n": None, "b": True},
                       1e-6, 1e-9) == []  # fmt: skip
    assert differences(base, {"a": [1.0, 2.0 * (1 + 1e-5)], "s": "ok", "n": None, "b": True},
                       1e-6, 1e-9)  # fmt: skip
    assert differences(base, {"a": [1.0], "s": "ok", "n": None, "b": True}, 1e-6, 1e-9)
    assert differences(base, {"a": [1.0, 2.0], "s": "fall", "n": None, "b": True}, 1e-6, 1e-9)
    assert differences(base, {"a": [1.0, 2.0], "s": "ok", "n": 0.0, "b": True}, 1e-6, 1e-9)
    assert differences(base, {"a": [1.0, 2.0], "s": "ok", "n": None, "b": 1}, 1e-6, 1e-9)
    assert differences(base, {"a": [1.0, 2.0], "s": "ok", "n": None}, 1e-6, 1e-9)


def test_every_case_has_a_golden_file() -> None:
    on_disk = {p.stem for p in golden.GOLDEN_DIR.glob("*.json")}
    assert on_disk == set(golden.CASES)


@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_rollout_matches_golden_log(name: str) -> None:
    record = json.loads(golden.golden_path(name).read_text())
    assert record["argv"] == golden.CASES[name], "case changed: regenerate with the script"
    assert record["rtol"] == golden.RTOL and record["atol"] == golden.ATOL
    actual = golden.run_case(record["argv"])
    diffs = differences(record["result"], actual, golden.RTOL, golden.ATOL)
    version = (
        ""
        if record["mujoco"] == mujoco.__version__
        else f" (golden written with mujoco {record['mujoco']}, running {mujoco.__version__})"
    )
    assert not diffs, f"{name}: {len(diffs)} difference(s){version}:\n" + "\n".join(diffs[:20])
