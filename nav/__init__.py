"""Navigation on occupancy grids: maps, potential field, the midpoint planner,
baselines, costmap, local control and avoidance. No PyBullet, no serial ports."""
