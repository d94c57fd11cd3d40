"""How a session's end is judged: goal reached, success, ground truth or not.

A simulated base (or a virtual base served by this process) has ground truth:
the goal is judged from the true pose, within twice the goal tolerance, since the
robot stops when it *believes* (odometry) it is within one tolerance. A real or
external base (``driver.kind: serial`` without ``virtual_base``) has none: the
simulated world the session builds never moves, so the goal is judged from the
pose estimate (odometry, or the localizer when there is one) and the summary says
``ground_truth: false``; truth-based figures (``goal_error_m``, collisions,
clearances) are ``None`` there.
"""

from __future__ import annotations

GOAL_TRUTH_FACTOR = 2.0
"""With ground truth, the goal counts as reached within this many goal tolerances."""


def has_ground_truth(driver_kind: str, virtual_base: bool) -> bool:
    """True unless the base is real or external (a serial base not served here)."""
    return not (driver_kind == "serial" and not virtual_base)


def goal_reached(believed_reached: bool, goal_error_m: float | None, *, ground_truth: bool,
                 tolerance_m: float) -> bool:
    """Whether the session reached its (last) goal.

    Parameters
    ----------
    believed_reached: the robot's estimate is within ``tolerance_m`` of every goal in turn.
    goal_error_m: true distance to the last goal at the end (m), or None if unknown.
    ground_truth: whether ``goal_error_m`` comes from a real ground truth.
    tolerance_m: ``nav.goal_tolerance_m``.

    Returns
    -------
    With ground truth: ``believed_reached and goal_error_m <= 2 * tolerance_m``
    (``goal_error_m`` None counts as within). Without: ``believed_reached``.
    """
    if not believed_reached:
        return False
    if not ground_truth or goal_error_m is None:
        return True
    return goal_error_m <= GOAL_TRUTH_FACTOR * tolerance_m


def session_success(reached: bool, collisions: int | None, interrupted: bool,
                    end_reason: str) -> bool:
    """Exit 0 or 1: the goal reached, no collision seen (None: not observable), not
    interrupted, and the session ended because of the goal."""
    return (reached and not collisions and not interrupted
            and end_reason == "goal_reached")
