"""The package's shape: layers import downward only (ARCHITECTURE.md), from the module graph.

Every ``import`` of a ballwalk_sim module, at module top or inside a function, is an edge of
the graph built here with ``ast``; an edge from a lower layer to a higher one fails. Modules
of one layer may import each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "ballwalk_sim"

# Layers, lowest first. A module's layer is that of the longest prefix listed.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    (
        "base",
        (
            "ballwalk_sim",  # the package __init__
            "ballwalk_sim.errors",
            "ballwalk_sim.resources",
            "ballwalk_sim.jsonio",
            "ballwalk_sim.glselect",
            "ballwalk_sim.deterministic_qp",
            "ballwalk_sim.numerics",
            "ballwalk_sim.progress",
            "ballwalk_sim.formatting",
            "ballwalk_sim.plant",
            "ballwalk_sim.variants",  # named model variants, applied by plant.load_plant
            "ballwalk_sim.native",  # MuJoCo's C API for numba-compiled loops
            # data passed between all layers (scenario, result types) and TOML loading
            "ballwalk_sim.sim.scenario",
            "ballwalk_sim.sim.asano_options",
            "ballwalk_sim.sim.result",
            "ballwalk_sim.control.spec",
        ),
    ),
    ("theory", ("ballwalk_sim.theory",)),
    ("params", ("ballwalk_sim.params",)),
    ("control", ("ballwalk_sim.control",)),
    ("sim", ("ballwalk_sim.sim",)),
    # comparisons, stability tables, Floquet multipliers and the figures drawn from them
    ("analysis", ("ballwalk_sim.analysis", "ballwalk_sim.plots")),
    ("output", ("ballwalk_sim.cli_common", "ballwalk_sim.render", "ballwalk_sim.scenario_check")),
    ("walkers", ("ballwalk_sim.walkers",)),
    (
        "app",
        (
            "ballwalk_sim.report",
            "ballwalk_sim.report_pages",
            "ballwalk_sim.sweep",
            "ballwalk_sim.sweep_spec",
            "ballwalk_sim.sweep_executors",
            "ballwalk_sim.sweep_records",
            "ballwalk_sim.sweep_summary",
            "ballwalk_sim.floquet_cli",
            "ballwalk_sim.envs",  # dm_control environments of the registered walkers
            "ballwalk_sim.policies",  # the testbed controllers as dm_env policies
            "ballwalk_sim.render_cli",
            "ballwalk_sim.cli",
        ),
    ),
]
LAYER_NAMES = [name for name, _ in LAYERS]

# Upward imports tolerated for now, each with its reason; each must still occur (a stale entry
# fails), and no new one may appear.
KNOWN_UPWARD: set[tuple[str, str]] = {
    # bad-input checks (issue 13) look the walker up in the registry at call time; to go when
    # the caller (a walker's CLI, the sweep) passes its walker in, as finish_rollout does
    ("ballwalk_sim.cli_common", "ballwalk_sim.walkers"),
    ("ballwalk_sim.scenario_check", "ballwalk_sim.walkers"),
}


def layer_of(module: str) -> int:
    best, best_len = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_len:
                best, best_len = i, len(prefix)
    if best is None:
        raise AssertionError(f"module {module} is in no layer: add it to LAYERS")
    return best


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted((SRC / PACKAGE).rglob("*.py"))}


def imports(path: Path, known: set[str]) -> set[str]:
    """The ballwalk_sim modules ``path`` imports (``from a import b``: a.b if it is a module)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == PACKAGE}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] != PACKAGE:
                continue
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(sub if sub in known else node.module)
    return out


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {m: imports(p, known) - {m} for m, p in mods.items()}


def upward_edges() -> set[tuple[str, str]]:
    edges = set()
    for src, targets in graph().items():
        for dst in targets:
            if layer_of(dst) > layer_of(src):
                edges.add((src, dst))
    return edges


def test_every_module_is_in_a_layer():
    for m in modules():
        layer_of(m)


def test_no_module_imports_upward():
    new = sorted(upward_edges() - KNOWN_UPWARD)
    lines = [
        f"{s} ({LAYER_NAMES[layer_of(s)]}) -> {d} ({LAYER_NAMES[layer_of(d)]})" for s, d in new
    ]
    assert not new, "upward imports:\n" + "\n".join(lines)


def test_known_exceptions_are_still_current():
    stale = sorted(KNOWN_UPWARD - upward_edges())
    assert not stale, f"remove these fixed entries from KNOWN_UPWARD: {stale}"


def test_the_check_catches_an_upward_import(tmp_path):
    """The graph sees a function-local import as an edge, and the layer order flags it."""
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from ballwalk_sim.sweep import run_sweep\n")
    found = imports(src, {"ballwalk_sim.sweep"})
    assert found == {"ballwalk_sim.sweep"}
    assert layer_of("ballwalk_sim.sweep") > layer_of("ballwalk_sim.sim.batch")


@pytest.mark.parametrize(
    ("lower", "upper"),
    [
        ("ballwalk_sim.numerics", "ballwalk_sim.theory.rimless_wheel"),
        ("ballwalk_sim.theory.rimless_wheel", "ballwalk_sim.params.rimless_wheel"),
        ("ballwalk_sim.params.rimless_wheel", "ballwalk_sim.control.rimless_wheel"),
        ("ballwalk_sim.control.rimless_wheel", "ballwalk_sim.sim.rimless_wheel"),
        ("ballwalk_sim.sim.batch", "ballwalk_sim.analysis.floquet"),
        ("ballwalk_sim.analysis.compare", "ballwalk_sim.walkers"),
        ("ballwalk_sim.walkers", "ballwalk_sim.sweep"),
    ],
)
def test_layer_order(lower, upper):
    assert layer_of(lower) < layer_of(upper)
