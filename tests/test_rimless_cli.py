"""`ballwalk stability|rollout rimless-wheel` and the walker's validate section."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ballwalk_sim.cli import main

ROW_KEYS = {
    "tset",
    "valid",
    "rbar",
    "vminus_eq_analytic",
    "qbar_analytic",
    "vminus_eq_linear",
    "qbar_linear",
    "vminus_eq_nonlinear",
    "qbar_nonlinear",
    "vminus_eq_mujoco",
    "qbar_mujoco",
    "rbar_mujoco",
}


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_stability_json_keys_and_nulls(capsys):
    code, out, _ = run(capsys, "stability", "rimless-wheel", "--tset", "0.7:1.3:2", "--json")
    assert code == 0
    obj = json.loads(out)
    assert set(obj) == {"rows"}
    ok, bad = obj["rows"]
    assert set(ok) == ROW_KEYS and set(bad) == ROW_KEYS
    assert ok["valid"] is True and ok["qbar_analytic"] == pytest.approx(0.0881, abs=1e-3)
    assert ok["vminus_eq_mujoco"] is None  # not computed without --mujoco
    assert bad["valid"] is False and bad["qbar_analytic"] is None


@pytest.mark.slow
def test_stability_mujoco_writes_figures(capsys, tmp_path):
    code, out, _ = run(
        capsys,
        "stability",
        "rimless-wheel",
        "--tset",
        "0.7",
        "--mujoco",
        "--json",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    row = json.loads(out)["rows"][0]
    assert row["vminus_eq_mujoco"] == pytest.approx(row["vminus_eq_nonlinear"], rel=1e-3)
    assert row["rbar_mujoco"] == pytest.approx(0.8067, rel=2e-3)
    for name in ("fig4_qbar_vs_tset", "fig5_vminus_vs_tset"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
        assert (tmp_path / f"{name}.json").is_file()
    assert "rows" in json.loads((tmp_path / "stability.json").read_text())


def test_rollout_json(capsys):
    code, out, _ = run(capsys, "rollout", "rimless-wheel", "--steps", "3", "--json")
    assert code == 0
    obj = json.loads(out)
    assert obj["status"] == "ok"
    assert len(obj["steps"]) == 3
    for s in obj["steps"]:
        assert set(s) == {"t_impact", "vminus", "vplus"}
        assert s["vplus"] / s["vminus"] == pytest.approx(0.8067, rel=2e-3)


def test_rollout_passive(capsys):
    code, out, _ = run(
        capsys,
        "rollout",
        "rimless-wheel",
        "--passive",
        "--steps",
        "3",
        "--param",
        "slope=0.05",
        "--json",
    )
    assert code == 0
    assert json.loads(out)["status"] == "ok"


def test_diverging_rollout_reports_status(capsys):
    code, out, _ = run(
        capsys, "rollout", "rimless-wheel", "--steps", "4", "--push", "1:-6", "--json"
    )
    assert code == 0
    assert json.loads(out)["status"] != "ok"


@pytest.mark.parametrize(
    "argv",
    [
        ("rollout", "rimless-wheel", "--model", "/nonexistent/wheel.xml"),
        ("rollout", "rimless-wheel", "--param", "no_such_param=1"),
        ("rollout", "rimless-wheel", "--param", "hub_mass=abc"),
        ("rollout", "rimless-wheel", "--tset", "2.5"),
        ("rollout", "rimless-wheel", "--passive"),
        ("stability", "rimless-wheel", "--tset", "2.5"),
        ("stability", "rimless-wheel", "--tset", "0.5:x"),
    ],
)
def test_bad_input_one_line_error(capsys, argv):
    code, _out, err = run(capsys, *argv)
    assert code == 2
    assert err.startswith("ballwalk: error:") and err.count("\n") == 1
    assert "Traceback" not in err


def test_malformed_xml_and_unknown_toml_key(capsys, tmp_path):
    bad_xml = tmp_path / "bad.xml"
    bad_xml.write_text("<mujoco><worldbody><body>")
    code, _, err = run(capsys, "rollout", "rimless-wheel", "--model", str(bad_xml))
    assert code == 2 and err.count("\n") == 1
    bad_toml = tmp_path / "c.toml"
    bad_toml.write_text('law = "output_following"\ngain = 3\n')
    code, _, err = run(capsys, "rollout", "rimless-wheel", "--controller", str(bad_toml))
    assert code == 2 and "gain" in err and err.count("\n") == 1


@pytest.mark.slow
def test_validate_quick_section(tmp_path):
    """The quick section's checks all pass (its wall time is bench/bench_validate.py's job)."""
    from ballwalk_sim.walkers import rimless_wheel as W

    section = W.validate(tmp_path, quick=True)
    checked = [r for r in section.rows if r.passed is not None]
    assert len(checked) >= 19
    failed = [(r.quantity, r.source, r.predicted, r.measured) for r in checked if not r.passed]
    assert not failed
    assert all(f.is_file() for f in section.figures)
    assert any("deadbeat" in r.quantity for r in section.rows)
    # the report's card shows Fig. 4; the Q-bar and v- rows link the figure that shows them
    assert section.key_figure == section.figures[0] and section.data.is_file()
    linked = {r.quantity: Path(r.figure).name for r in section.rows if r.figure}
    assert set(linked.values()) == {"fig4_qbar_vs_tset.png", "fig5_vminus_vs_tset.png"}
    assert all(("Q-bar" in q) == (f.startswith("fig4")) for q, f in linked.items())
