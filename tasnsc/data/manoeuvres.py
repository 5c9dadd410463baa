"""One vocabulary for what a walker does at a corner, shared by the spec, the simulator, the
synthetic scenes, the protocol and the tables.

- :class:`Manoeuvre`: the walker's first move at a corner, the protocol's label. ``cross1`` /
  ``cross2``: over the road beside curb 1 / curb 2 of that corner (it leaves the block towards
  ``y' < 0`` / ``x' < 0``); ``none``: it stays on the block's sidewalks.
- :class:`Route`: a simulated walker's whole plan (the keys of a spec's ``demand.route_mix``):
  ``walk_on`` (stays on the block), ``cross1`` / ``cross2``, ``cross_both`` (over one road, then
  the other: to the opposite corner), ``turn_back`` (up to the corner, then back).
  :data:`FIRST_MANOEUVRE` gives each route's first move.

Old words are still read where they can be on disk, and mapped:

========================  ===========================  ======================================
where                     old word                     now
========================  ===========================  ======================================
spec ``route_mix`` keys   ``continue``                 ``walk_on``
spec ``route_mix`` keys   ``cross_one``                half ``cross1``, half ``cross2``
simulator's first move    ``turn`` / ``straight``      ``cross1`` / ``cross2`` (walkers then
                                                       approached along curb 1 only)
simulator's first move    ``stay``                     ``none``
synthetic routes          ``cross_same``               ``cross1`` or ``cross2``: the road beside
                                                       the sidewalk the walker arrives on
synthetic routes          ``cross_other``              the other road's crossing
synthetic routes          ``turn``                     ``walk_on``
========================  ===========================  ======================================

Labels are written as plain strings (``Manoeuvre.CROSS1.value == "cross1"``); both enums are
``StrEnum``, so a member also compares equal to its string.
"""

from __future__ import annotations

from enum import StrEnum


class Manoeuvre(StrEnum):
    """A walker's first move at a corner (the protocol's label)."""

    CROSS1 = "cross1"
    CROSS2 = "cross2"
    NONE = "none"


class Route(StrEnum):
    """A simulated walker's plan at the corner it approaches (a key of ``demand.route_mix``)."""

    WALK_ON = "walk_on"
    CROSS1 = "cross1"
    CROSS2 = "cross2"
    CROSS_BOTH = "cross_both"
    TURN_BACK = "turn_back"


#: the labels, in the order tables list them
MANOEUVRES: tuple[str, ...] = tuple(m.value for m in Manoeuvre)
#: the routes, in the order specs list them
ROUTES: tuple[str, ...] = tuple(r.value for r in Route)
#: each route's first move; ``cross_both`` starts over either road (the simulator draws which)
FIRST_MANOEUVRE: dict[str, str | None] = {
    Route.WALK_ON.value: Manoeuvre.NONE.value, Route.TURN_BACK.value: Manoeuvre.NONE.value,
    Route.CROSS1.value: Manoeuvre.CROSS1.value, Route.CROSS2.value: Manoeuvre.CROSS2.value,
    Route.CROSS_BOTH.value: None,
}
#: old spellings of a first move (the simulator's before walkers approached along both curbs)
LEGACY_MANOEUVRES = {"turn": Manoeuvre.CROSS1.value, "straight": Manoeuvre.CROSS2.value, "stay": Manoeuvre.NONE.value}
#: old ``route_mix`` keys, each as shares of current routes
LEGACY_ROUTES = {"continue": {Route.WALK_ON.value: 1.0},
                 "cross_one": {Route.CROSS1.value: 0.5, Route.CROSS2.value: 0.5}}


def crossing(curb: int) -> str:
    """The manoeuvre over the road beside curb ``curb`` (1 or 2) of a corner."""
    if curb not in (1, 2):
        raise ValueError(f"curb: expected 1 or 2, got {curb!r}")
    return Manoeuvre.CROSS1.value if curb == 1 else Manoeuvre.CROSS2.value


def parse_manoeuvre(word, where: str = "manoeuvre") -> str:
    """A label from a file: a current one, or an old spelling (:data:`LEGACY_MANOEUVRES`)."""
    w = str(word).strip().lower()
    if w in MANOEUVRES:
        return w
    if w in LEGACY_MANOEUVRES:
        return LEGACY_MANOEUVRES[w]
    raise ValueError(f"{where}: unknown manoeuvre {word!r}; expected one of {', '.join(MANOEUVRES)}")


def route_mix_from_file(mix):
    """A ``route_mix`` table as read from a spec, with old keys (:data:`LEGACY_ROUTES`) turned into
    current ones (shares added up). Anything that is not a table of numbers is returned as it is,
    for the spec's validation to name.
    """
    if not isinstance(mix, dict) or not any(k in LEGACY_ROUTES for k in mix):
        return mix
    out: dict = {}
    for k, v in mix.items():
        if k in LEGACY_ROUTES and isinstance(v, (int, float)) and not isinstance(v, bool):
            for new, share in LEGACY_ROUTES[k].items():
                out[new] = out.get(new, 0.0) + share * v
        else:
            out[k] = out.get(k, 0.0) + v if k in out and isinstance(v, (int, float)) else v
    return out
