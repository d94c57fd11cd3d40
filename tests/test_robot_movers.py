"""Mover behaviours: dwell stops, the social-force walker, contact step-back, per-seed draws."""

import math

import numpy as np
import pytest
from apfnav.robot.movers import (
    Agent,
    Dwell,
    DwellPath,
    MoverState,
    SocialForceParams,
    agent_repulsion,
    make_walker,
    realise,
)
from apfnav.robot.sim_movers import WaypointPath
from apfnav.robot.sim_world import SimWorld

ROBOT_R = 0.178          # Kobuki body radius (URDF)


def world(spec, seed=0):
    return SimWorld(spec, rng=np.random.default_rng(seed))


def walker_spec(behaviour, **kw):
    m = {"waypoints_m": [[0.0, 0.0], [5.0, 0.0]], "radius_m": 0.25, "speed_m_s": 1.0,
         "mode": "once", "behaviour": behaviour}
    m.update(kw)
    return m


def run(w, seconds, every=1):
    """Step ``w`` and record (t, mover state, robot pose) every ``every`` physics steps."""
    out = []
    for _ in range(int(round(seconds * 240)) // every):
        w.step(every)
        out.append((w.time_s, w.mover_states()[0], w.robot_pose()))
    return out


def surface_gap(s, pose):
    return math.hypot(s.x_m - pose[0], s.y_m - pose[1]) - s.radius_m - ROBOT_R


# ------------------------------------------------------------------ dwell
def test_dwell_path_stands_still_for_its_dwell_time_at_its_waypoint():
    # 0 -> 1 (2 m at 0.5 m/s: 4 s), stand 3 s at waypoint 1, then 1 -> 2 (4 s)
    path = DwellPath([[0, 0], [2, 0], [2, 2]], 0.5, "once", 1.0, Dwell((1,), 3.0))
    assert path.period_s == pytest.approx(4 + 3 + 4)
    for t in np.linspace(5.0, 8.0 - 1e-9, 13):               # arrives at 1 + 4 = 5 s
        assert path.state(t) == pytest.approx((2.0, 0.0, 0.0, 0.0))
    assert path.state(4.0)[:3] == pytest.approx((1.5, 0.0, 0.5))
    assert path.state(9.0)[:4] == pytest.approx((2.0, 0.5, 0.0, 0.5))
    # without stops it is the WaypointPath
    plain = DwellPath([[0, 0], [2, 0], [2, 2]], 0.5, "loop", 0.0, Dwell((), 0.0))
    ref = WaypointPath([[0, 0], [2, 0], [2, 2]], 0.5, "loop")
    for t in np.linspace(0, 20, 41):
        assert plain.state(t) == pytest.approx(ref.state(t))


def test_dwell_pingpong_stops_at_every_pass():
    path = DwellPath([[0, 0], [1, 0], [2, 0]], 1.0, "pingpong", 0.0, Dwell((1,), 2.0))
    # out: 0-1 m (1 s), stand 2 s, 1-2 m (1 s), back 2-1 m (1 s), stand 2 s, 1-0 (1 s)
    assert path.period_s == pytest.approx(8.0)
    assert path.state(2.0)[:2] == pytest.approx((1.0, 0.0))
    assert path.state(6.0) == pytest.approx((1.0, 0.0, 0.0, 0.0))
    assert path.state(7.5)[:3] == pytest.approx((0.5, 0.0, -1.0))


def test_dwell_walker_in_the_world_is_stationary_for_its_dwell_time():
    spec = {"movers": [walker_spec("dwell", waypoints_m=[[1, 3], [3, 3], [5, 3]],
                                   dwell={"at": [1], "duration_s": 4.0}, speed_m_s=0.8)]}
    with world(spec) as w:
        rec = run(w, 10.0, every=12)                          # 20 Hz
    arrive = 2.0 / 0.8
    still = [s for t, s, _ in rec if arrive + 1e-6 < t < arrive + 4.0 - 1e-6]
    assert len(still) >= 70
    for s in still:
        assert (s.x_m, s.y_m, s.vx_m_s, s.vy_m_s) == pytest.approx((3.0, 3.0, 0.0, 0.0))
    moving = [s for t, s, _ in rec if arrive + 4.0 + 0.1 < t < arrive + 4.0 + 2.0]
    assert moving and all(s.vx_m_s == pytest.approx(0.8) for s in moving)


# --------------------------------------------------------------- reactive
def test_reactive_walker_steps_around_a_robot_on_its_line_and_scripted_walks_into_it():
    spec = {"robot_start": {"xy_m": [2.5, 0.0]}}
    with world({**spec, "movers": [walker_spec("reactive")]}) as w:
        rec = run(w, 9.0, every=4)
        assert w.collisions == 0
    gaps = [surface_gap(s, pose) for _, s, pose in rec]
    assert min(gaps) > 0.15                               # kept its distance
    assert max(abs(s.y_m) for _, s, _ in rec) > 0.3       # left its straight line
    final = rec[-1][1]
    assert final.x_m == pytest.approx(5.0, abs=0.3)       # and still got to its goal
    assert all(math.hypot(s.vx_m_s, s.vy_m_s) <= 1.0 + 1e-9 for _, s, _ in rec)

    with world({**spec, "movers": [walker_spec("scripted")]}) as w:
        rec = run(w, 3.0, every=4)
        assert w.collisions == 1                              # the invisible robot case
    assert min(surface_gap(s, pose) for _, s, pose in rec) < 0.02
    assert all(abs(s.y_m) < 0.01 for _, s, _ in rec)


def test_social_force_head_on_pushes_back_and_to_the_right():
    p = SocialForceParams()
    # walker at the origin heading +x, other dead ahead at 1 m
    fx, fy = agent_repulsion(0.0, 0.0, 0.25, 1.0, 0.0, Agent(1.0, 0.0, 0, 0, 0.25), p)
    mag = p.a_m_s2 * math.exp((0.5 - 1.0) / p.b_m)
    assert (fx, fy) == pytest.approx((-mag, -p.side_bias * mag))   # right = -y
    # the same other behind the walker counts with the behind weight, no side push
    fx, fy = agent_repulsion(0.0, 0.0, 0.25, -1.0, 0.0, Agent(1.0, 0.0, 0, 0, 0.25), p)
    assert (fx, fy) == pytest.approx((-p.behind_weight * mag, 0.0))
    # beyond range_m: nothing
    assert agent_repulsion(0, 0, 0.25, 1, 0, Agent(4.0, 0, 0, 0, 0.25), p) == (0.0, 0.0)


# ---------------------------------------------------------------- contact
@pytest.mark.parametrize("behaviour", ["scripted", "dwell", "reactive"])
def test_on_contact_the_walker_steps_back_and_the_collision_counts(behaviour):
    """The robot drives into a walker standing at its first waypoint (it starts at
    t = 100 s), then stops: the walker steps back 0.3 m instead of shoving it."""
    from apfnav.robot.sim_base import SimDriveBase

    extra = {"dwell": {"at": [1], "duration_s": 1.0}} if behaviour == "dwell" else {}
    spec = {"robot_start": {"xy_m": [0.0, 0.0]},
            "movers": [walker_spec(behaviour, waypoints_m=[[1.0, 0.0], [5.0, 0.0]],
                                   start_time_s=100.0, **extra)]}
    with world(spec) as w:
        base = SimDriveBase(w)
        base.set_twist(0.3, 0.0)
        t_touch, rec = None, []
        for _ in range(150):                                 # 5 s at 30 Hz
            base.tick()
            if t_touch is None and w.in_contact():
                t_touch = w.time_s
                base.set_twist(0.0, 0.0)
            rec.append((w.time_s, w.mover_states()[0], w.robot_pose()))
        assert t_touch is not None
        assert w.collisions == 1 and w.mover_contacts() == [1]
    gaps = np.array([surface_gap(s, pose) for _, s, pose in rec])
    times = np.array([t for t, _, _ in rec])
    # one second after the touch it stands about 0.3 m clear of the robot (which
    # coasted a few cm), and the gap grew all along the step back
    later = gaps[(times > t_touch + 1.05) & (times < t_touch + 1.5)]
    assert later.min() > 0.2 and later.max() < 0.4
    backing = gaps[(times > t_touch + 0.3) & (times < t_touch + 1.0)]
    assert np.all(np.diff(backing) > 0)
    # the robot was not shoved back
    x_robot = np.array([pose[0] for _, _, pose in rec])
    assert np.all(np.diff(x_robot[times > t_touch]) > -1e-3)


def test_scripted_walker_resumes_its_route_after_the_robot_leaves():
    w = make_walker("scripted", realise(0, waypoints_m=[[0, 0], [4, 0]], speed_m_s=1.0,
                                         mode="once"))
    dt = 1 / 240
    t = 0.0
    robot_far = Agent(10.0, 10.0, 0, 0, ROBOT_R)
    while t < 1.0:                                  # walk 1 m
        t += dt
        w.step(t, dt, None, (), (np.zeros((0, 6)), np.zeros((0, 4))))
    w.touch(t, (1.3, 0.0))                          # touched from ahead at x = 1
    t_touch = t
    xs = []
    while t < 6.0:
        t += dt
        w.step(t, dt, robot_far if w.needs_robot else None, (),
               (np.zeros((0, 6)), np.zeros((0, 4))))
        xs.append((t, w.x_m))
    x_back = min(x for _, x in xs)
    assert x_back == pytest.approx(1.0 - 0.3, abs=0.01)          # stepped back 0.3 m
    # back 1 s, pause 0.5 s, walk 0.3 m back to the route (0.3 s): 1.8 s lost
    assert w.delay_s == pytest.approx(1.8, abs=0.02)
    assert w.x_m == pytest.approx(min(4.0, 6.0 - t_touch - 1.8 + 1.0), abs=0.02)
    assert w.reaction is None


# ------------------------------------------------------------- variation
VARIED = {"movers": [
    {"waypoints_m": [[1, 1], [4, 1]], "speed_band_m_s": [0.4, 1.0], "start_time_jitter_s": 3.0,
     "offset_jitter_m": [0.5, 0.2]},
    {"waypoints_m": [[1, 3], [4, 3]], "speed_m_s": 0.6, "start_time_jitter_s": 2.0}]}


def realised(seed):
    with world(VARIED, seed) as w:
        return [p.to_dict() for p in w.mover_params()]


def test_same_seed_same_realised_movers_and_different_seeds_differ():
    a, b, c = realised(7), realised(7), realised(8)
    assert a == b
    assert a != c
    for params in (a, c):
        first = params[0]
        assert 0.4 <= first["speed_m_s"] <= 1.0
        assert 0.0 <= first["start_time_s"] <= 3.0
        assert abs(first["offset_m"][0]) <= 0.5 and abs(first["offset_m"][1]) <= 0.2
        assert first["waypoints_m"][0] == pytest.approx([1 + first["offset_m"][0],
                                                         1 + first["offset_m"][1]])
        assert params[1]["speed_m_s"] == 0.6 and params[1]["offset_m"] == [0.0, 0.0]
    speeds = {realised(s)[0]["speed_m_s"] for s in range(6)}
    assert len(speeds) == 6


def test_worlds_without_variation_keep_their_random_streams():
    """No jitter: no child generator is spawned, so the base and camera children
    (spawned after the world) are the same as in a world without movers."""
    plain = {"movers": [{"waypoints_m": [[1, 1], [4, 1]], "speed_m_s": 0.5}]}
    with world(plain, 3) as w1, world({}, 3) as w2:
        assert w1.spawn_rng().random() == w2.spawn_rng().random()
    with world(VARIED, 3) as w3, world({}, 3) as w4:
        assert w3.spawn_rng().random() != w4.spawn_rng().random()


def test_mover_states_are_named_tuples_in_the_old_order():
    with world({"movers": [{"waypoints_m": [[1, 1], [3, 1]], "speed_m_s": 0.5,
                            "radius_m": 0.3}]}) as w:
        w.step(240)
        s = w.mover_states()[0]
    assert isinstance(s, MoverState)
    body, x, y, vx, vy, r = s
    assert (s.id, s.x_m, s.y_m, s.vx_m_s, s.vy_m_s, s.radius_m) == (body, x, y, vx, vy, r)
    assert (x, y, vx, vy, r) == pytest.approx((1.5, 1.0, 0.5, 0.0, 0.3))


@pytest.mark.parametrize("item, match", [
    ({"waypoints_m": [[0, 0], [1, 0]], "behaviour": "wander"}, "scripted, dwell, reactive"),
    ({"waypoints_m": [[0, 0], [1, 0]], "behaviour": "dwell"}, "needs dwell"),
    ({"waypoints_m": [[0, 0], [1, 0]], "speed_band_m_s": [1.0, 0.5]}, "lo <= hi"),
    ({"waypoints_m": [[0, 0], [1, 0]], "behaviour": "dwell",
      "dwell": {"at": [5], "duration_s": 1}}, "out of range"),
])
def test_bad_mover_specs_raise(item, match):
    with pytest.raises(ValueError, match=match):
        world({"movers": [item]})
