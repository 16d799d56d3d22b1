"""A walker's stability rows (predictions and MuJoCo measurements) over a T_set grid."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ballwalk_sim.progress import progress


def tset_grid(
    load: Callable,
    stability_row: Callable,
    tsets: Sequence[float],
    with_mujoco: bool,
    overrides: dict[str, float] | None,
    model: str | None,
    controller: str | None,
    show_progress: bool,
) -> tuple[list[dict], list[dict]]:
    """A walker's ``stability_row`` over a T_set grid (s): (rows, extras). ``load(overrides,
    model)`` compiles a plant; the overrides reach only the MuJoCo plant, the predictions use
    the nominal model."""
    nominal = load(None, model)
    plant = load(overrides, model) if overrides else None
    rows, extras = [], []
    for t in progress(tsets, desc="T_set", disable=not show_progress or None):
        r, e = stability_row(nominal, float(t), with_mujoco, plant, controller)
        rows.append(r)
        extras.append(e)
    return rows, extras
