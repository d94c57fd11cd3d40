"""Planners by name: the registry the config's ``nav.planner`` chooses from.

``make_planner("midpoint", g=1.0, gamma=1.0)`` builds the bidirectional-APF
midpoint planner; ``"astar"`` the 8-connected A* baseline; ``"apf"`` classic
APF (gradient descent on the attractive + repulsive potential). Each entry takes
the keyword parameters its constructor takes; an unknown name raises
``ValueError`` listing the known ones (no silent fallback). Adding a planner is
one entry here (and its name in the config's ``nav.planner`` choices).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from apfnav.nav.planner import Planner


def _midpoint(**kw: Any) -> Planner:
    from apfnav.nav.midpoint import MidpointPlanner
    return MidpointPlanner(**kw)


def _astar(**kw: Any) -> Planner:
    from apfnav.nav.astar import AStarPlanner
    return AStarPlanner(**kw)


def _apf(**kw: Any) -> Planner:
    from apfnav.nav.apf import ClassicAPFPlanner
    return ClassicAPFPlanner(**kw)


PLANNERS: dict[str, Callable[..., Planner]] = {
    "midpoint": _midpoint,
    "astar": _astar,
    "apf": _apf,
}
"""Planner name -> factory taking the planner's keyword parameters."""


def make_planner(name: str, **params: Any) -> Planner:
    """The planner registered as ``name``, built with ``params``.

    Raises
    ------
    ValueError : unknown name (the message lists the registered names).
    """
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; choose one of {sorted(PLANNERS)}") from None
    return factory(**params)
