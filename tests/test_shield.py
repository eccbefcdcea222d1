"""The lidar speed shield (agents/learners/shield.py): its geometry against closed forms, and in
pymunk a robot commanded at full speed into a wall stops short of it (without the shield it
hits)."""

import math

import numpy as np
import pytest

from agents.learners.shield import ShieldWrapper, SpeedShield, StuckRecovery
from disinfect_env.envs import DisinfectNavEnv
from disinfect_env.maps import GridMap


def shield(n=4, **kw):
    # rays at -pi, -pi/2, 0, pi/2 (backwards, right, ahead, left): ray_offsets' 360-degree order
    base = dict(ray_angles=tuple(-math.pi + 2 * math.pi * np.arange(n) / n), max_range_m=5.0,
                radius_m=0.3, v_max=0.5, a_max=1.0, control_dt=0.1, stop_margin_m=0.05,
                side_margin_m=0.05)
    return SpeedShield(**{**base, **kw})


def lidar(ranges_m, max_range=5.0):
    return np.asarray(ranges_m, dtype=np.float32) / max_range


def test_free_travel_closed_forms():
    s = shield()
    w = 0.35
    # a return 2 m ahead (ray 2) only: the body touches it after 2 - w
    f, b = s.free_travel(lidar([5, 5, 2.0, 5]))
    assert f == pytest.approx(2.0 - w, abs=1e-6) and b == math.inf
    # behind (ray 0) at 1 m
    f, b = s.free_travel(lidar([1.0, 5, 5, 5]))
    assert f == math.inf and b == pytest.approx(1.0 - w, abs=1e-6)
    # returns abeam (rays 1 and 3) at 0.31 m, inside the widened body but at x = 0: neither
    # ahead nor behind, so free both ways
    f, b = s.free_travel(lidar([5, 0.31, 5, 0.31]))
    assert f == math.inf and b == math.inf
    # an oblique return: ray at +30 deg, range r; x = r cos, y = r sin; travel x - sqrt(w^2 - y^2)
    s12 = shield(n=12)  # ray 7 is at -pi + 7 pi / 6 = pi / 6
    r = 0.6
    obs = np.ones(12, dtype=np.float32)
    obs[7] = r / 5.0
    x, y = r * math.cos(math.pi / 6), r * math.sin(math.pi / 6)
    f, _ = s12.free_travel(obs)
    assert f == pytest.approx(x - math.sqrt(w * w - y * y), abs=1e-6)
    # wider than the body: ignored
    obs[7] = 1.0 / 5.0  # y = 0.5 > w
    assert s12.free_travel(obs)[0] == math.inf
    # a wall alongside at a 2 cm gap: with no side margin its returns ahead of abeam do not
    # block (the body never reaches them driving straight), with 5 cm they do
    obs = np.ones(24, dtype=np.float32)
    obs[17] = (0.32 / math.sin(math.radians(75))) / 5.0  # ray 17 of 24: 75 deg to the left
    assert shield(n=24).free_travel(obs)[0] == 0.0
    assert shield(n=24, side_margin_m=0.0).free_travel(obs)[0] == math.inf
    # overlapping already (touching): no travel that way
    assert s.free_travel(lidar([5, 5, 0.3, 5]))[0] == 0.0


def test_speed_cap_brakes_within_the_free_travel():
    s = shield()
    for free in (0.05, 0.1, 0.2, 0.3, 5.0):
        v = s.speed_cap(free)
        d = free - s.stop_margin_m
        if d <= 0:
            assert v == 0.0
        elif v < s.v_max:  # the cap is tight: one step at v, then braking at a_max
            assert v * s.control_dt + v * v / (2 * s.a_max) == pytest.approx(d, rel=1e-9)
        else:
            assert s.v_max * s.control_dt + s.v_max ** 2 / (2 * s.a_max) <= d
    assert s.speed_cap(math.inf) == s.v_max


def test_filter_clips_only_the_speed():
    s = shield()
    obs = lidar([0.4, 5, 0.5, 5])  # 0.5 ahead, 0.4 behind
    a = s.filter(obs, np.array([1.0, 0.7], dtype=np.float32))
    assert a[1] == np.float32(0.7)
    assert a[0] == pytest.approx(s.speed_cap(0.5 - 0.35) / s.v_max, rel=1e-6)
    a = s.filter(obs, np.array([-1.0, -1.0], dtype=np.float32))
    assert a[0] == pytest.approx(-s.speed_cap(0.4 - 0.35) / s.v_max, rel=1e-6)
    assert a[1] == np.float32(-1.0)
    # commands inside the cap are unchanged; a batch filters row by row
    batch = np.stack([obs, lidar([5, 5, 5, 5])])
    acts = np.array([[0.01, 0.2], [1.0, -0.3]], dtype=np.float32)
    out = s.filter(batch, acts)
    assert np.array_equal(out, acts) and out is not acts
    # forward-only robots: v = (a0 + 1) / 2 v_max, the cap applies to that speed
    fo = shield(reverse=False)
    a = fo.filter(obs, np.array([1.0, 0.0], dtype=np.float32))
    assert (a[0] + 1) / 2 == pytest.approx(fo.speed_cap(0.15) / fo.v_max, rel=1e-6)
    # json round trip
    assert SpeedShield.from_json(s.to_json()) == s


def corridor():
    occ = np.zeros((3, 12), dtype=int)
    occ[:, 10:] = 1  # a wall at x = 10
    return GridMap.from_array(occ, start=(1.5, 1.5), goal=(0.5, 0.5))


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_full_speed_at_a_wall_stops_short_in_pymunk(direction):
    heading = 0.0 if direction > 0 else math.pi  # drive towards x = 10 forwards or backwards
    results = {}
    for shielded in (False, True):
        env = DisinfectNavEnv(grid=corridor(), max_episode_steps=400)
        if shielded:
            env = ShieldWrapper(env)
        env.reset(seed=0, options={"start": (4.0, 1.5, heading)})
        for _ in range(300):
            _, _, term, trunc, info = env.step(np.array([direction, 0.0], dtype=np.float32))
            assert not (term or trunc)
        results[shielded] = (info["collisions"], float(info["pose"][0]))
        env.close()
    radius = 0.3
    assert results[False][0] >= 1  # the scenario is real: unshielded, pymunk reports a contact
    n, x = results[True]
    gap = 10.0 - x - radius
    assert n == 0 and 0.0 < gap
    # and it is not timid: it stops within the margin plus one step at the crawl it ends with
    assert gap < 0.05 + 0.05


def test_penalty_is_the_clipped_command_per_second():
    plain = ShieldWrapper(DisinfectNavEnv(grid=corridor(), max_episode_steps=400))
    paid = ShieldWrapper(DisinfectNavEnv(grid=corridor(), max_episode_steps=400), penalty=2.0)
    for w in (plain, paid):
        obs, _ = w.reset(seed=0, options={"start": (8.5, 1.5, 0.0)})
    costs = []
    for k in range(60):
        a = np.array([1.5 if k % 2 else 1.0, 0.0], dtype=np.float32)  # 1.5 is clipped to 1
        expect = -2.0 * 0.1 * abs(1.0 - float(paid.shield.filter(obs, a)[0]))
        o1, r1, *_, i1 = plain.step(a)
        obs, r2, *_, i2 = paid.step(a)
        assert np.array_equal(o1, obs) and "reward_shield" not in i1  # same physics
        assert i2["reward_shield"] == pytest.approx(expect, abs=1e-12)
        assert r2 == pytest.approx(r1 + expect, abs=1e-12)
        costs.append(expect)
    assert costs[0] == 0.0  # 1.2 m from the wall nothing is clipped
    assert min(costs) == pytest.approx(-0.2, abs=0.01)  # at rest by the wall: all of it
    with pytest.raises(ValueError, match="penalty"):
        ShieldWrapper(DisinfectNavEnv(grid=corridor()), penalty=-1.0)


def test_recovery_counts_stuck_steps_then_drives_to_the_freer_side():
    s = shield()
    rec = StuckRecovery(s, stuck_steps=3, recover_steps=2)
    obs = np.concatenate([lidar([0.3, 5, 5, 5]), np.zeros(5, dtype=np.float32)])  # wall behind
    back = np.array([-1.0, 0.4], dtype=np.float32)
    outs = [rec.act(obs, back) for _ in range(6)]
    assert [float(o[0]) for o in outs[:3]] == [0.0, 0.0, 0.0]  # capped: nothing behind is free
    assert [float(o[1]) for o in outs[:3]] == [np.float32(0.4)] * 3  # turn rate untouched
    assert rec.recoveries == 1
    assert all(float(o[0]) == 1.0 and float(o[1]) == 0.0 for o in outs[3:5])  # forward is free
    assert float(outs[5][0]) == 0.0 and rec.count == 1  # back to the policy, counting again
    # a robot that moves is not stuck; reset clears the episode's state
    moving = obs.copy()
    moving[4 + 3] = 0.1  # speed_v: the entry after goal distance and bearing
    rec.act(moving, back)
    assert rec.count == 0
    rec.reset()
    assert (rec.count, rec.left, rec.recoveries) == (0, 0, 0)
    with pytest.raises(ValueError, match="stuck_steps"):
        StuckRecovery(s, stuck_steps=0)
    with pytest.raises(ValueError, match="share"):
        StuckRecovery(s, share=1.5)
    # JSON: round trip; the first version's absolute "clip" loads with the relative test
    back_again = StuckRecovery.from_json(s, StuckRecovery(s, stuck_steps=4).to_json())
    assert back_again.to_json() == StuckRecovery(s, stuck_steps=4).to_json()
    with pytest.warns(UserWarning, match="clip"):
        old = StuckRecovery.from_json(s, {"stuck_steps": 10, "recover_steps": 15, "clip": 0.5,
                                          "still": 0.02})
    assert (old.share, old.min_command) == (0.5, 0.05)
    with pytest.raises(ValueError, match="unknown keys"):
        StuckRecovery.from_json(s, {"stuck_step": 3})


def test_recovery_share_is_relative_to_the_command():
    """A slow creep backwards into a wall is as stuck as a full-speed reverse (the deadlock
    that a weak policy showed on rooms30); a near-zero command is not asking to move."""
    s = shield()
    obs = np.concatenate([lidar([0.3, 5, 5, 5]), np.zeros(5, dtype=np.float32)])  # wall behind
    for asked, stuck in ((-0.19, True), (-0.06, True), (-0.04, False), (0.0, False)):
        rec = StuckRecovery(s, stuck_steps=3)
        for _ in range(3):
            out = rec.act(obs, np.array([asked, -0.3], dtype=np.float32))
        assert (rec.recoveries == 1) == stuck, asked
        assert float(out[0]) == 0.0
    # a forward-only robot (command -1 is rest): half speed into a wall ahead is stuck,
    # its command -1 (standing still, as asked) is not
    fo = shield(reverse=False)
    ahead = np.concatenate([lidar([5, 5, 0.3, 5]), np.zeros(5, dtype=np.float32)])
    for asked, stuck in ((0.0, True), (-1.0, False)):
        rec = StuckRecovery(fo, stuck_steps=3)
        for _ in range(3):
            out = rec.act(ahead, np.array([asked, 0.0], dtype=np.float32))
        assert float(out[0]) == -1.0 and (rec.recoveries == 1) == stuck, asked
    # forward at 0.3 with 5 m free: nothing taken, not stuck even when standing still
    rec = StuckRecovery(s, stuck_steps=1)
    rec.act(obs, np.array([0.3, 0.0], dtype=np.float32))
    assert rec.recoveries == 0


def test_recovery_gets_a_robot_off_a_wall_in_pymunk():
    """A policy that only ever asks to reverse, backed against the wall at x = 10: shielded it
    stays put without a contact; with the recovery it gets away from the wall, still without."""
    final = {}
    for with_recovery in (False, True):
        env = ShieldWrapper(DisinfectNavEnv(grid=corridor(), max_episode_steps=400))
        rec = StuckRecovery(env.shield)
        obs, _ = env.reset(seed=0, options={"start": (9.6, 1.5, math.pi)})  # back 0.1 m off
        xs = []
        for _ in range(60):
            a = np.array([-1.0, 0.0], dtype=np.float32)
            a = rec.act(obs, a) if with_recovery else env.shield.filter(obs, a)
            obs, _, _, _, info = env.step(a)
            xs.append(float(info["pose"][0]))
        assert info["collisions"] == 0
        final[with_recovery] = (min(xs), rec.recoveries)
    assert final[False][0] > 9.6 - 1e-6 and final[False][1] == 0
    assert final[True][0] < 9.6 - 0.3 and final[True][1] >= 1


def test_wrapper_needs_continuous_actions_and_a_reset():
    with pytest.raises(ValueError, match="continuous"):
        ShieldWrapper(DisinfectNavEnv(grid=corridor(), discrete=True))
    w = ShieldWrapper(DisinfectNavEnv(grid=corridor()))
    with pytest.raises(RuntimeError, match="reset"):
        w.step(np.zeros(2, dtype=np.float32))


def test_bad_values_are_named():
    with pytest.raises(ValueError, match="stop_margin_m"):
        shield(stop_margin_m=-0.1)
    with pytest.raises(ValueError, match="side_margin_m"):
        shield(side_margin_m=float("nan"))
    with pytest.raises(ValueError, match="a_max"):
        shield(a_max=0.0)


def _obs(ranges, goal_m, bearing, speed=0.0, geodesic=None):
    """A flat observation of the 4-ray test shield: lidar, goal distance / 20 m, bearing sin and
    cos, speeds (and the three geodesic entries)."""
    tail = [goal_m / 20.0, math.sin(bearing), math.cos(bearing), speed, 0.0]
    if geodesic is not None:
        d, a = geodesic
        tail += [d / 20.0, math.sin(a), math.cos(a)]
    return np.concatenate([lidar(ranges), np.asarray(tail, dtype=np.float32)])


def test_progress_recovery_spins_towards_the_way_then_drives():
    """A policy that dithers 0.6 m from a goal behind it (no speed taken away, so the stuck
    test never fires): after progress_steps without 0.1 m of progress the robot turns in place
    towards the goal, then drives forward through the shield; off by default."""
    s = shield()
    dither = [np.array([0.3, 0.2], np.float32), np.array([-0.3, -0.2], np.float32)]
    behind_left = _obs([5, 5, 5, 5], 0.6, math.radians(135))
    off = StuckRecovery(s)
    assert all(np.array_equal(off.act(behind_left, dither[i % 2]),
                              s.filter(behind_left, dither[i % 2])) for i in range(50))
    rec = StuckRecovery(s, progress_steps=5, recover_steps=3)
    outs = [rec.act(behind_left, dither[i % 2]) for i in range(6)]
    assert all(np.array_equal(o, dither[i % 2]) for i, o in enumerate(outs[:6]))
    assert rec.spin_left == rec.spin_steps and rec.recoveries == 1
    spin = rec.act(behind_left, dither[0])
    assert float(spin[0]) == 0.0 and float(spin[1]) == 1.0  # rest, full left turn (ccw)
    right = _obs([5, 5, 5, 5], 0.6, math.radians(-25))
    assert float(rec.act(right, dither[0])[1]) == pytest.approx(-math.radians(25) / 0.5,
                                                                rel=1e-5)
    aligned = _obs([5, 5, 5, 5], 0.6, math.radians(10))  # within align_deg: go
    drives = [rec.act(aligned, dither[1]) for _ in range(3)]
    assert all(float(d[0]) == 1.0 and float(d[1]) == 0.0 for d in drives)
    assert np.array_equal(rec.act(aligned, dither[1]), dither[1])  # the policy again
    # a wall ahead: the drive goes through the shield
    rec = StuckRecovery(s, progress_steps=1, recover_steps=2)
    walled = _obs([5, 5, 0.36, 5], 3.0, 0.0)
    rec.act(walled, dither[0])
    rec.act(walled, dither[0])  # no progress for one step: spin (already aligned) then drive
    assert float(rec.act(walled, dither[0])[0]) == 0.0  # 0.36 m ahead: the shield says rest


def test_progress_recovery_reads_the_geodesic_way_and_counts_progress():
    s = shield()
    rec = StuckRecovery(s, progress_steps=3)
    a = np.array([0.5, 0.0], np.float32)
    # the goal ahead across a wall, the way round it to the right: geodesic entries rule
    for d in (5.0, 4.8, 4.6, 4.4, 4.2):  # 0.2 m closer per step: progress, no trigger
        rec.act(_obs([5, 5, 5, 5], 2.0, 0.0, geodesic=(d, -math.pi / 2)), a)
    assert rec.recoveries == 0 and rec.best == pytest.approx(4.2, abs=1e-5)
    for _ in range(3):  # 2 cm per step: 6 cm in all, less than progress_m
        d -= 0.02
        rec.act(_obs([5, 5, 5, 5], 2.0, 0.0, geodesic=(d, -math.pi / 2)), a)
    assert rec.recoveries == 1
    turn = rec.act(_obs([5, 5, 5, 5], 2.0, 0.0, geodesic=(d, -math.pi / 2)), a)
    assert float(turn[1]) == -1.0  # towards the way (right), not the goal's bearing (ahead)
    with pytest.raises(ValueError, match="not a flat"):
        rec.act(np.zeros(7, np.float32), a)
    with pytest.raises(ValueError, match="progress_steps"):
        StuckRecovery(s, progress_steps=-1)
    with pytest.raises(ValueError, match="align_deg"):
        StuckRecovery(s, align_deg=0.0)
    j = StuckRecovery(s, progress_steps=60).to_json()
    assert StuckRecovery.from_json(s, j).to_json() == j
    old = {k: v for k, v in j.items() if k not in ("progress_steps", "progress_m", "align_deg",
                                                   "spin_steps")}
    assert StuckRecovery.from_json(s, old).progress_steps == 0  # earlier files: off


def test_progress_recovery_counts_dosing_as_progress_on_the_room_task():
    """DisinfectRoom-v1's observation (the nav one with the geodesic entries, then
    room_coverage and target_deficit): standing still while the target's deficit falls is
    progress (it is dosing), standing still while nothing changes is not."""
    s = shield()
    rec = StuckRecovery(s, progress_steps=3)
    a = np.array([0.0, 0.0], np.float32)

    def room_obs(cov, deficit):
        return np.concatenate([_obs([5, 5, 5, 5], 3.0, 0.0, geodesic=(1.0, 0.5)),
                               np.array([cov, deficit], np.float32)])

    for k in range(10):  # dwelling: the deficit falls by 0.02 per step
        rec.act(room_obs(0.2, 0.8 - 0.02 * k), a)
    assert rec.recoveries == 0
    for _ in range(4):  # nothing happens
        rec.act(room_obs(0.2, 0.62), a)
    assert rec.recoveries == 1
