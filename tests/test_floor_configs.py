"""The floor-plan library (configs/floors/): every config validates, with the prior map
and with world.knowledge=unknown; the plans have the stated geometry (fast, no PyBullet)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from apfnav.nav.grid import GridMap
from apfnav.nav.potential import inflate
from scipy import ndimage

from apfnav.config import load_config

FLOORS = Path(__file__).resolve().parents[1] / "configs" / "floors"
CONFIGS = sorted(FLOORS.glob("*.yaml"))


def test_the_library_has_the_five_kinds_of_floor():
    assert {p.stem for p in CONFIGS} >= {"office", "hospital", "open_plan", "home", "warehouse"}


@pytest.mark.parametrize("knowledge", ["known", "unknown"])
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_floor_validates_and_every_goal_is_reachable(path, knowledge):
    cfg = load_config(path, [f"world.knowledge={knowledge}"])
    assert cfg.world.knowledge.mode == knowledge
    assert len(cfg.goals) >= 10
    assert cfg.session.timeout_s >= 300
    if knowledge == "unknown":
        assert not cfg.known_grid().occupied.any()
    # every goal lies in the start's free region of the inflated ground-truth grid
    grid = cfg.static_grid()
    blocked = inflate(grid, cfg.inflation_m / grid.resolution_m).blocked
    labels, _ = ndimage.label(~blocked, structure=np.ones((3, 3), bool))
    cells = [grid.world_to_cell(np.asarray(p)) for p in [cfg.session.start.xy_m, *cfg.goals]]
    regions = {int(labels[c[1], c[0]]) for c in cells}
    assert 0 not in regions and len(regions) == 1


def clear_width_m(grid: GridMap, x_m: float, y0_m: float, y1_m: float) -> float:
    """Free run (m) along the column at x between y0 and y1 (the opening of a wall along
    x, or a corridor's width measured across it)."""
    c = int(grid.world_to_cell(np.array([x_m, 0.0]))[0])
    rows = [int(grid.world_to_cell(np.array([x_m, y]))[1]) for y in (y1_m, y0_m)]
    col = ~grid.occupied[rows[0]:rows[1] + 1, c]
    return float(col.sum() * grid.resolution_m)


def test_office_corridor_and_doors_have_the_stated_clear_widths():
    grid = load_config(FLOORS / "office.yaml").static_grid()
    # corridor: 1.2 m between the walls at y = 4.35 and 5.65 (0.1 m thick)
    col = ~grid.occupied[:, int(grid.world_to_cell(np.array([4.0, 0.0]))[0])]
    rows = [int(grid.world_to_cell(np.array([4.0, y]))[1]) for y in (5.55, 4.45)]
    assert col[rows[0]:rows[1] + 1].all()
    corridor = clear_width_m(grid, 4.0, 4.3, 5.7)
    assert 1.1 <= corridor <= 1.5
    # doors: a 0.9 m opening in the corridor wall, measured along it
    row = int(grid.world_to_cell(np.array([0.0, 4.35]))[1])
    for xc in (2.3, 7.0, 11.7):
        c0, c1 = (int(grid.world_to_cell(np.array([x, 4.35]))[0]) for x in (xc - 1.0, xc + 1.0))
        door = float((~grid.occupied[row, c0:c1 + 1]).sum() * grid.resolution_m)
        assert 0.8 <= door <= 0.9 + 1e-9


def test_warehouse_is_a_ros_map_with_its_own_resolution_and_origin():
    cfg = load_config(FLOORS / "warehouse.yaml")
    assert cfg.world.map is not None and cfg.world.map.file.endswith(".yaml")
    grid = cfg.map_grid()
    assert grid.resolution_m == pytest.approx(0.05)
    assert grid.origin_m == (0.0, 0.0)
    assert cfg.size_m == pytest.approx((24.0, 16.0))
    # an aisle between two racks: 1.6 m clear at x = 6 between y = 3.0 and 4.6
    assert clear_width_m(grid, 6.0, 2.9, 4.7) == pytest.approx(1.6, abs=0.051)


HOLDOUT = sorted((FLOORS / "holdout").glob("*.yaml"))


@pytest.mark.parametrize("path", HOLDOUT, ids=lambda p: p.stem)
def test_holdout_floor_validates_and_every_goal_is_reachable(path):
    """The hold-out floors (never tuned on) are as sound as the library's."""
    cfg = load_config(path)
    grid = cfg.static_grid()
    blocked = inflate(grid, cfg.inflation_m / grid.resolution_m).blocked
    labels, _ = ndimage.label(~blocked, structure=np.ones((3, 3), bool))
    cells = [grid.world_to_cell(np.asarray(p)) for p in [cfg.session.start.xy_m, *cfg.goals]]
    regions = {int(labels[c[1], c[0]]) for c in cells}
    assert 0 not in regions and len(regions) == 1
