"""What the live view draws (issue 12): the debug items built from the session's picture
(:func:`apfnav.robot.debug_draw.draw_items`) against hand-computed geometry and colours,
and, in PyBullet DIRECT mode, that :class:`apfnav.robot.sim_gui.DebugItems` hands
exactly those items to ``addUserDebugLine`` / ``addUserDebugText`` /
``addUserDebugPoints`` (the calls go to the real PyBullet through a wrapper that only
records their arguments and results)."""

from __future__ import annotations

import math
import os
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest
from apfnav.nav.costmap import Costmap
from apfnav.robot.debug_draw import (
    COLLISION_RGB,
    FORECAST_RGB,
    MIDPOINT_RGB,
    OCCUPIED_RGB,
    PLAN_RGB,
    TRACK_RGB,
    Z_M,
    DebugLine,
    DebugPoint,
    DebugText,
    DrawItems,
    circle,
    draw_items,
)
from apfnav.robot.odometry import Pose2D
from apfnav.robot.sim_gui import DebugItems, SimGui
from apfnav.tracking.cv import ConstantVelocityPredictor
from apfnav.tracking.tracker import Track

from apfnav.recording.live_view import LiveView
from apfnav.stages.plan import PlanState
from apfnav.stages.types import Tick, TrackingOut

H = math.sqrt(0.5)  # cos 45 deg


def test_a_plan_is_a_blue_polyline_on_the_floor():
    items = draw_items(plan_xy=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]]))
    assert items == DrawItems(lines=(
        DebugLine((0.0, 0.0, Z_M), (1.0, 0.0, Z_M), PLAN_RGB),
        DebugLine((1.0, 0.0, Z_M), (1.0, 2.0, Z_M), PLAN_RGB)))


@pytest.mark.parametrize("plan", [None, np.zeros((0, 2)), np.array([[3.0, 4.0]])])
def test_no_plan_or_a_single_waypoint_draws_nothing(plan):
    assert draw_items(plan_xy=plan) == DrawItems()


def test_a_track_is_a_circle_a_velocity_segment_and_its_id():
    items = draw_items(tracks=[(7, 1.0, 2.0, 0.5, -0.25, 0.4)])
    ring = items.lines[:8]
    # the octagon's vertices at 0, 45, ..., 360 degrees on the 0.4 m circle around (1, 2)
    want = [(1.0 + 0.4 * c, 2.0 + 0.4 * s) for c, s in
            [(1, 0), (H, H), (0, 1), (-H, H), (-1, 0), (-H, -H), (0, -1), (H, -H), (1, 0)]]
    for k, ln in enumerate(ring):
        assert ln.start_m == pytest.approx((*want[k], Z_M), abs=1e-12)
        assert ln.end_m == pytest.approx((*want[k + 1], Z_M), abs=1e-12)
        assert ln.rgb == TRACK_RGB
    assert items.lines[8] == DebugLine((1.0, 2.0, Z_M), (1.5, 1.75, Z_M), TRACK_RGB)
    assert len(items.lines) == 9
    assert items.texts == (DebugText("#7", (1.0, 2.0, 1.0), TRACK_RGB),)
    assert items.points == ()


def test_a_collision_is_a_red_cross_with_a_label():
    items = draw_items(collision_xy=(2.0, -1.0))
    assert items.lines == (
        DebugLine((1.8, -1.2, Z_M), (2.2, -0.8, Z_M), COLLISION_RGB),
        DebugLine((1.8, -0.8, Z_M), (2.2, -1.2, Z_M), COLLISION_RGB))
    assert items.texts == (DebugText("collision", (2.0, -1.0, 0.6), COLLISION_RGB),)


def test_points_midpoints_forecasts_and_occupied_cells_at_their_heights_and_colours():
    items = draw_items(midpoints_xy=np.array([[1.0, 1.0]]),
                       futures_xy=[np.array([[0.0, 0.0], [0.5, 0.0]])],
                       forecast_cells_xy=np.array([[0.25, 0.75]]),
                       occupied_xy=np.array([[3.0, 3.0], [3.1, 3.0]]))
    assert items.lines == (DebugLine((0.0, 0.0, Z_M), (0.5, 0.0, Z_M), TRACK_RGB),)
    assert items.points == (
        DebugPoint((1.0, 1.0, 0.1), MIDPOINT_RGB),
        DebugPoint((0.0, 0.0, Z_M), TRACK_RGB), DebugPoint((0.5, 0.0, Z_M), TRACK_RGB),
        DebugPoint((0.25, 0.75, 0.02), FORECAST_RGB),
        DebugPoint((3.0, 3.0, 0.05), OCCUPIED_RGB), DebugPoint((3.1, 3.0, 0.05), OCCUPIED_RGB))


def test_everything_at_once_keeps_the_documented_order_and_counts():
    """lines: plan (2), track ring + velocity (9), forecast path (1), collision (2);
    texts: track labels then the collision's."""
    items = draw_items(plan_xy=np.array([[0, 0], [1, 0], [2, 0]]), collision_xy=(1.0, 1.0),
                       tracks=[(1, 3.0, 0.0, 0.0, 0.0, 0.2), (2, 4.0, 0.0, 1.0, 0.0, 0.3)],
                       futures_xy=[np.array([[4.0, 0.0], [5.0, 0.0]])])
    colours = [ln.rgb for ln in items.lines]
    assert colours == [PLAN_RGB] * 2 + [TRACK_RGB] * 18 + [TRACK_RGB] + [COLLISION_RGB] * 2
    assert [t.text for t in items.texts] == ["#1", "#2", "collision"]
    assert items.lines[2:10] == tuple(circle(3.0, 0.0, 0.2, TRACK_RGB))


class RecordingPyBullet:
    """Passes every debug-item call to the real :mod:`pybullet` and records its keyword
    arguments, positional arguments and result (nothing replaced, only watched)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple, dict, int]] = []

    def __getattr__(self, name: str):
        real = getattr(p, name)

        def call(*args, **kwargs):
            out = real(*args, **kwargs)
            self.calls.append((name, args, kwargs, out))
            return out
        return call

    def of(self, name: str) -> list[tuple[tuple, dict, int]]:
        return [(a, k, out) for n, a, k, out in self.calls if n == name]


@pytest.fixture
def direct():
    client = p.connect(p.DIRECT)
    try:
        yield client
    finally:
        p.disconnect(physicsClientId=client)


SCENE = {"plan_xy": np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0]]),
         "tracks": [(4, 3.0, 3.0, 0.5, 0.0, 0.25)], "collision_xy": (2.0, 2.0),
         "midpoints_xy": np.array([[1.0, 1.0]]), "occupied_xy": np.array([[0.5, 0.5]])}


def test_direct_mode_gets_exactly_the_drawn_items_and_returns_minus_one(direct):
    """Every line, text and point of draw_items reaches PyBullet with its endpoints,
    colour and text, on the session's client. PyBullet DIRECT keeps no debug items: each
    call returns -1 (so only the arguments can be checked there)."""
    items = draw_items(**SCENE)
    rec = RecordingPyBullet()
    DebugItems(direct, api=rec).show(items)
    lines = rec.of("addUserDebugLine")
    assert [(tuple(a[0]), tuple(a[1]), tuple(k["lineColorRGB"])) for a, k, _ in lines] == \
        [(ln.start_m, ln.end_m, ln.rgb) for ln in items.lines]
    texts = rec.of("addUserDebugText")
    assert [(a[0], tuple(a[1]), tuple(k["textColorRGB"])) for a, k, _ in texts] == \
        [(t.text, t.at_m, t.rgb) for t in items.texts]
    ((pa, pk, _),) = rec.of("addUserDebugPoints")
    assert [tuple(x) for x in pa[0]] == [q.at_m for q in items.points]
    assert [tuple(c) for c in pa[1]] == [q.rgb for q in items.points]
    assert all(k["physicsClientId"] == direct for _, _, k, _ in rec.calls)
    assert all(k["lifeTime"] == 0 for _, _, k, _ in rec.calls)
    assert {out for _, _, _, out in rec.calls} == {-1}


def test_a_smaller_redraw_replaces_and_hides_the_rest_of_the_pool(direct):
    """Second redraw with 2 lines and no texts after 14 lines and 2 texts: the same number
    of calls, every one a replace of its pooled item (the ids PyBullet returned: -1 in
    DIRECT), the first two with the new lines, the rest hidden under the floor in
    black."""
    rec = RecordingPyBullet()
    items = DebugItems(direct, api=rec)
    items.show(draw_items(**SCENE))
    n_lines = len(rec.of("addUserDebugLine"))
    assert n_lines == 2 + 9 + 2 and len(rec.of("addUserDebugText")) == 2
    rec.calls.clear()
    small = draw_items(plan_xy=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    items.show(small)
    lines = rec.of("addUserDebugLine")
    assert len(lines) == n_lines
    assert all(k["replaceItemUniqueId"] == -1 for _, k, _ in lines)
    assert [(tuple(a[0]), tuple(a[1])) for a, _, _ in lines[:2]] == \
        [(ln.start_m, ln.end_m) for ln in small.lines]
    for a, k, _ in lines[2:]:
        assert list(a[0]) == list(a[1]) == [0.0, 0.0, -10.0]
        assert list(k["lineColorRGB"]) == [0, 0, 0]
    texts = rec.of("addUserDebugText")
    assert len(texts) == 2 and all(a[0] == "" for a, _, _ in texts)
    ((pa, pk, _),) = rec.of("addUserDebugPoints")
    assert [list(x) for x in pa[0]] == [[0.0, 0.0, -10.0]]  # no points: one hidden
    assert "replaceItemUniqueId" in pk


@pytest.mark.skipif(not os.environ.get("DISPLAY"),
                    reason="no X display (try: xvfb-run -a python -m pytest "
                           "tests/test_gui_draw_items.py)")
def test_the_gui_window_gets_the_drawn_items_and_keeps_them_under_their_ids():
    """The same through SimGui on a real GUI client: draw() hands PyBullet exactly
    ``last_items`` (= draw_items of its arguments), and unlike DIRECT the GUI keeps each
    item: every id is >= 0 and distinct, and the next redraw replaces those ids."""
    client = p.connect(p.GUI)
    try:
        gui = SimGui(client)
        rec = RecordingPyBullet()
        gui.items.api = rec
        gui.draw(0.0, **SCENE)
        assert gui.last_items == draw_items(**SCENE)
        lines = rec.of("addUserDebugLine")
        assert [(tuple(a[0]), tuple(a[1]), tuple(k["lineColorRGB"])) for a, k, _ in lines] \
            == [(ln.start_m, ln.end_m, ln.rgb) for ln in gui.last_items.lines]
        ids = [out for _, _, _, out in rec.calls]
        assert all(i >= 0 for i in ids) and len(set(ids)) == len(ids)
        rec.calls.clear()
        gui.draw(1.0, plan_xy=SCENE["plan_xy"])
        replaced = [k["replaceItemUniqueId"] for _, _, k, _ in rec.calls]
        assert sorted(replaced) == sorted(ids)
    finally:
        p.disconnect(physicsClientId=client)


def test_the_live_view_turns_session_state_into_the_known_items():
    """LiveView.scene on hand-built session state, through draw_items: the plan from the
    waypoint last passed, the confirmed track only (ring, velocity, label), its
    constant-velocity mean path over the 1 s horizon (every 0.25 s), the collision, the
    latest plan's midpoints and the one occupied cell within 2 m of the robot."""
    costmap = Costmap((40, 40), 0.1, (0.0, 0.0))
    costmap.known[:] = False
    costmap.known[30, 25] = costmap.known[0, 0] = True  # (2.55, 0.95): near; (0.05, 3.95): not
    costmap.reset()
    walker = Track(id=3, x=np.array([2.0, 0.5, 1.0, 0.0]), P=0.01 * np.eye(4), confirmed=True,
                   radius_m=0.3)
    tentative = Track(id=4, x=np.array([0.5, 0.0, 3.0, 0.0]), P=np.eye(4))
    view = LiveView(None, costmap, predictor=ConstantVelocityPredictor((0.0, 0.0, 4.0, 4.0)),
                    horizon_s=1.0)
    scene = view.scene(
        tick=Tick(1.0, 1 / 30, Pose2D(2.0, 1.0, 0.0), None),
        plan=PlanState(waypoints_m=np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]),
                       index=2, found=True),
        tracking=TrackingOut(tracks=[walker, tentative], moving=[walker]),
        prediction=SimpleNamespace(point_m=np.array([2.5, 1.0])),
        truth=SimpleNamespace(trace=SimpleNamespace(plans=[object()], midpoints=[[1.0, 0.5]])))
    items = draw_items(**scene)
    future = [(2.0 + 0.5 * t, 1.0) for t in (0.0, 0.25, 0.5, 0.75, 1.0)]
    want = DrawItems(
        lines=(DebugLine((1.0, 0.0, Z_M), (2.0, 0.0, Z_M), PLAN_RGB),
               DebugLine((2.0, 0.0, Z_M), (3.0, 0.0, Z_M), PLAN_RGB),
               *circle(2.0, 1.0, 0.3, TRACK_RGB),
               DebugLine((2.0, 1.0, Z_M), (2.5, 1.0, Z_M), TRACK_RGB),
               *(DebugLine((*a, Z_M), (*b, Z_M), TRACK_RGB)
                 for a, b in zip(future[:-1], future[1:], strict=True)),
               DebugLine((2.3, 0.8, Z_M), (2.7, 1.2, Z_M), COLLISION_RGB),
               DebugLine((2.3, 1.2, Z_M), (2.7, 0.8, Z_M), COLLISION_RGB)),
        texts=(DebugText("#3", (2.0, 1.0, 1.0), TRACK_RGB),
               DebugText("collision", (2.5, 1.0, 0.6), COLLISION_RGB)),
        points=(DebugPoint((1.0, 0.5, 0.1), MIDPOINT_RGB),
                *(DebugPoint((*xy, Z_M), TRACK_RGB) for xy in future),
                DebugPoint((2.55, 0.95, 0.05), OCCUPIED_RGB)))
    assert len(items.lines) == len(want.lines) and items.texts == want.texts
    for got, exp in zip(items.lines, want.lines, strict=True):
        assert got.rgb == exp.rgb
        assert np.allclose(got.start_m, exp.start_m) and np.allclose(got.end_m, exp.end_m)
    assert [q.rgb for q in items.points] == [q.rgb for q in want.points]
    assert np.allclose([q.at_m for q in items.points], [q.at_m for q in want.points])
