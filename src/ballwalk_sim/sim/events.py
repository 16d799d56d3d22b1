"""Contact events (touch-down, lift-off) from MuJoCo contacts, for any walker.

Contacts in ``MjData`` describe the state for which collision was last run. After
``mj_step`` that is the state *before* integration, so event logic must call ``mj_forward``
(or use the ``mj_step1``/``mj_step2`` split, whose ``mj_step1`` runs collision on the current
state) before reading contacts; otherwise every impact is detected one step late.

MuJoCo only reports a contact once the geoms penetrate (or come within the margin), so a
detected touch-down is up to one physics step late; :func:`crossing_time_back` gives the
time since the geometric crossing from the penetration depth and the normal approach speed.

Frames: all vectors are in the world frame; the contact normal ``frame[0:3]`` points from
``geom1`` to ``geom2`` (MuJoCo's convention).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class ContactInfo:
    """One active contact between a tracked geom and its counterpart.

    index: row in ``data.contact``; geom: the tracked geom id; other: the other geom id;
    dist: signed distance (m, negative = penetration); pos: contact point (world, m);
    normal: unit normal pointing from ``other`` towards ``geom`` (world);
    normal_speed: relative speed of ``geom`` along ``normal`` (m/s, negative = approaching);
    slip_speed: tangential relative speed (m/s); force: contact force in the contact frame
    (normal, tangent1, tangent2; N) as returned by ``mj_contactForce`` (sign: ``geom`` pushed
    along ``normal`` for a positive normal force).
    """

    index: int
    geom: int
    other: int
    dist: float
    pos: np.ndarray
    normal: np.ndarray
    normal_speed: float
    slip_speed: float
    force: np.ndarray


def geom_ids(model: mujoco.MjModel, names: Iterable[str]) -> np.ndarray:
    """Geom ids for names (KeyError with the name if one is missing)."""
    return np.array([model.geom(n).id for n in names], dtype=int)


def active_contacts(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    tracked: np.ndarray,
    others: np.ndarray | None = None,
) -> dict[int, list[int]]:
    """Map tracked geom id -> contact rows in ``data.contact`` touching it (cheap: ids only).

    others: if given, only contacts whose counterpart is in this set count (e.g. the floor).
    """
    out: dict[int, list[int]] = {}
    n = data.ncon
    if n == 0:
        return out
    pairs = data.contact.geom[:n].tolist()
    tracked_set = set(np.asarray(tracked).tolist())
    other_set = None if others is None else set(np.asarray(others).tolist())
    for i, (g1, g2) in enumerate(pairs):
        if g1 in tracked_set and (other_set is None or g2 in other_set):
            out.setdefault(g1, []).append(i)
        elif g2 in tracked_set and (other_set is None or g1 in other_set):
            out.setdefault(g2, []).append(i)
    return out


def _geom_point_velocity(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, point: np.ndarray
) -> np.ndarray:
    """World linear velocity (m/s) of the material point of ``geom``'s body at ``point``."""
    body = int(model.geom_bodyid[geom])
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jacp, None, point, body)
    return jacp @ data.qvel


def contact_motion(
    model: mujoco.MjModel, data: mujoco.MjData, index: int, geom: int
) -> tuple[int, float, np.ndarray, np.ndarray, float, float]:
    """(other geom, dist, pos, normal, normal_speed, slip_speed) of contact row ``index``
    seen from tracked geom ``geom`` (the fields of :class:`ContactInfo` but the force; the
    cheap part for per-step sampling). Needs kinematics of the current state."""
    c = data.contact[index]
    g1, g2 = c.geom.tolist()
    other = g2 if g1 == geom else g1
    sign = 1.0 if g2 == geom else -1.0  # MuJoCo's normal points geom1 -> geom2
    normal = sign * c.frame[:3]
    pos = c.pos.copy()
    v_rel = _geom_point_velocity(model, data, geom, pos)
    if model.geom_bodyid[other] != 0:  # a geom of the world body (a floor) does not move
        v_rel = v_rel - _geom_point_velocity(model, data, other, pos)
    vn = float(normal @ v_rel)
    tangential = v_rel - vn * normal
    slip = math.sqrt(tangential.dot(tangential))  # = np.linalg.norm, bit for bit
    return other, float(c.dist), pos, normal, vn, slip


def contact_info(model: mujoco.MjModel, data: mujoco.MjData, index: int, geom: int) -> ContactInfo:
    """Full description of contact row ``index`` seen from tracked geom ``geom``.

    Needs kinematics of the current state (``mj_forward`` / ``mj_step1`` done).
    """
    other, dist, pos, normal, vn, slip = contact_motion(model, data, index, geom)
    force6 = np.zeros(6)
    mujoco.mj_contactForce(model, data, index, force6)
    return ContactInfo(index, geom, other, dist, pos, normal, vn, slip, force6[:3].copy())


def crossing_time_back(dist: float, normal_speed: float, dt: float) -> float:
    """Time (s) since the geometric touch-down, estimated from penetration and approach speed.

    dist < 0 is the penetration depth, normal_speed < 0 the approach speed; the result is
    dist / normal_speed clipped to [0, dt] (a contact is reported at most one step late).
    """
    if dist >= 0.0 or normal_speed >= 0.0:
        return 0.0
    return float(min(max(dist / normal_speed, 0.0), dt))


@dataclass(frozen=True)
class ContactEvent:
    """A change of the set of tracked geoms in contact: ``kind`` is 'touchdown' or 'liftoff'."""

    kind: str
    geom: int
    time: float


class ContactTracker:
    """Detect touch-down and lift-off of tracked geoms (feet) between successive calls.

    Call :meth:`update` once per physics step *after* collision ran on the current state
    (``mj_forward`` or ``mj_step1``). A geom must stay out of contact for ``min_gap`` seconds
    before a new touch-down of it counts (debounces contact chatter on impact).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        tracked: Iterable[int],
        others: Iterable[int] | None = None,
        min_gap: float = 0.0,
    ) -> None:
        self.tracked = np.array(list(tracked), dtype=int)
        self.others = None if others is None else np.array(list(others), dtype=int)
        self.min_gap = float(min_gap)
        self.in_contact: set[int] = set()
        self.last_contact_time: dict[int, float] = {}

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Adopt the contacts of the current state without reporting events."""
        self.in_contact = set(active_contacts(model, data, self.tracked, self.others))
        self.last_contact_time = {g: data.time for g in self.in_contact}

    def update(self, model: mujoco.MjModel, data: mujoco.MjData) -> list[ContactEvent]:
        """Events since the previous call (touch-downs first), and remember the new state."""
        now = set(active_contacts(model, data, self.tracked, self.others))
        events: list[ContactEvent] = []
        t = float(data.time)
        for g in sorted(now - self.in_contact):
            last = self.last_contact_time.get(g, -np.inf)
            if t - last > self.min_gap:
                events.append(ContactEvent("touchdown", g, t))
        for g in sorted(self.in_contact - now):
            events.append(ContactEvent("liftoff", g, t))
        for g in now:
            self.last_contact_time[g] = t
        self.in_contact = now
        return events


def contacts_of(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, others: np.ndarray | None = None
) -> list[ContactInfo]:
    """All contacts of one tracked geom, fully described."""
    rows = active_contacts(model, data, np.array([geom]), others).get(geom, [])
    return [contact_info(model, data, i, geom) for i in rows]
