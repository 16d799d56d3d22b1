"""The rimless wheel's start speed on disk: the stored value is the computed one, bit for bit,
and an unreadable or foreign entry is recomputed (not trusted)."""

from __future__ import annotations

import json

from ballwalk_sim.params.rimless_wheel import load, wheel_params
from ballwalk_sim.theory import rimless_wheel_reference as ref


def test_start_speed_from_disk_is_the_computed_one(tmp_path, monkeypatch):
    monkeypatch.setenv("BALLWALK_CACHE", str(tmp_path))
    p = wheel_params(load())
    compute = ref.start_speed.__wrapped__  # past the per-process cache
    computed = compute(p, 0.7)
    (entry,) = (tmp_path / "rimless_start").glob("*.json")
    assert json.loads(entry.read_text())["vplus"] == computed
    calls = []
    monkeypatch.setattr(ref, "_start_speed", lambda *a: calls.append(a) or -1.0)
    assert compute(p, 0.7) == computed and not calls  # read, not recomputed
    entry.write_text(json.dumps({"key": "another key", "vplus": 5.0}))
    assert compute(p, 0.7) == -1.0 and len(calls) == 1  # a foreign entry is not trusted
    entry.write_text("{not json")
    assert compute(p, 0.7) == -1.0 and len(calls) == 2
    monkeypatch.setenv("BALLWALK_CACHE", "off")
    assert compute(p, 0.8) == -1.0 and len(calls) == 3
    assert len(list((tmp_path / "rimless_start").glob("*.json"))) == 1  # nothing written
