"""The runtime controller: the simulator's commands from its observations alone, and
its behaviour on missing, unusable and late frames."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.runtime.controller import RuntimeController, SafetyParams, is_ok
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.log import StepRecord
from tt1d_ctrl.runtime.observation import Bearings, Image, Triplets
from tt1d_ctrl.sim import simulation
from tt1d_ctrl.sim.scenario_io import load_scenario

SIMS = Path(__file__).resolve().parent.parent / "sims"


def _recorded(monkeypatch, sc):
    """Simulate ``sc``, keeping every observation handed to the controller."""
    seen: list = []

    class Recording(simulation.Measure):
        def __call__(self, pose):
            obs = super().__call__(pose)
            seen.append(obs)
            return obs

    monkeypatch.setattr(simulation, "Measure", Recording)
    res = simulation.simulate(sc)
    monkeypatch.undo()
    return res, seen


def _controller(sc, views, log=None):
    """A controller built from the scenario's tables, as a robot's user would."""
    est = Estimator(
        sc.sensor,
        seed=sc.seed,
        covariance=sc.scheme == "pb" and sc.pb.measurement_noise == "estimated",
        views=views,
    )
    return simulation.make_controller(sc, est, log)


@pytest.mark.parametrize("name", ["ib_polar", "paper_ib", "paper_pb"])
def test_a_fresh_controller_on_the_observations_gives_the_simulated_commands(
    monkeypatch, name
):
    """The simulator is one client: the same observations and odometry, the same
    commands (to 1e-12; the same code path, so in fact exactly)."""
    sc = load_scenario(SIMS / f"{name}.toml")
    res, seen = _recorded(monkeypatch, sc)
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
    views = (m.sensor.theta1, m.sensor.theta3)
    ctrl = _controller(sc, views)
    period = 1.0 / sc.ib.rate if sc.scheme == "ib" else sc.pb.Ts
    for k, obs in enumerate(seen):
        odo = res.u[k - 1] if k > 0 else np.zeros(2)
        cmd = ctrl.step(k * period, obs, odo)
        assert cmd.status == "ok"
        # the plant clips to its limits; the command before clipping is the law's
        np.testing.assert_allclose(
            np.clip([cmd.v, cmd.omega], [-sc.robot.v_max, -sc.robot.omega_max],
                    [sc.robot.v_max, sc.robot.omega_max]), res.u[k], atol=1e-12,
        )  # fmt: skip
    assert ctrl.k == res.u.shape[0]
    assert isinstance(ctrl.log, StepRecord)
    np.testing.assert_array_equal(ctrl.log.determined[: ctrl.k], res.determined)


@pytest.fixture
def running():
    """A polar-law controller after 30 good steps of the paper's start."""
    sc = load_scenario(SIMS / "ib_polar.toml")
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
    ctrl = _controller(sc, (m.sensor.theta1, m.sensor.theta3))
    pose = np.array(sc.robot.x0)
    for k in range(30):
        cmd = ctrl.step(0.1 * k, m(pose), np.zeros(2))
        pose = pose + 0.1 * np.array([-math.sin(pose[2]), math.cos(pose[2]), 0.0]) * (
            cmd.v
        )
    return ctrl, m, pose, cmd


def test_a_missing_frame_holds_then_stops(running):
    ctrl, m, pose, last = running
    held = ctrl.step(3.0, None, np.zeros(2))
    assert (held.v, held.omega) == (last.v, last.omega)
    assert held.status == "holding: frame missing" and not held.stopped
    ctrl.step(3.1, None, np.zeros(2))
    stop = ctrl.step(3.3, None, np.zeros(2))  # 0.4 s > hold_s = 0.25 s
    assert stop.stopped and (stop.v, stop.omega) == (0.0, 0.0)
    assert stop.status.startswith("stopped: frame missing, for 0.4 s")
    # stopped for good: a good frame later does not restart it
    again = ctrl.step(3.4, m(pose), np.zeros(2))
    assert again.stopped and again.v == 0.0


def test_unusable_frames_are_held_and_named(running):
    ctrl, m, pose, last = running
    # the last good step was at 2.9 s, the next is due at 3.0; hold_s = 0.25 s
    bad = ctrl.step(3.0, Image(np.zeros((4, 4))), np.zeros(2))  # float, not uint8
    assert bad.status.startswith("holding: undecodable image")
    bad = ctrl.step(3.1, Bearings(np.full(60, np.nan)), np.zeros(2))
    assert bad.status == "holding: bearings not finite, or not 1-D"
    short = Triplets(np.zeros(5), np.zeros(4), np.zeros(5))
    bad = ctrl.step(3.15, short, np.zeros(2))  # still due (since 3.0)
    assert bad.status.startswith("holding: bearings of unequal")
    assert (bad.v, bad.omega) == (last.v, last.omega)
    ok = ctrl.step(3.2, m(pose), np.zeros(2))
    assert ok.status == "ok"


def test_the_clock_jumping_stops_the_robot(running):
    ctrl, m, pose, _ = running
    back = ctrl.step(2.5, m(pose), np.zeros(2))  # before the last step, 2.9 s
    assert back.stopped and "the clock went from 2.9" in back.status


def test_a_late_step_stops_the_robot(running):
    ctrl, m, pose, _ = running
    late = ctrl.step(5.0, m(pose), np.zeros(2))
    assert late.stopped and "no step for 2.1 s" in late.status


def test_waiting_for_the_first_frame():
    sc = load_scenario(SIMS / "ib_polar.toml")
    ctrl = _controller(sc, None, StepRecord(2))
    cmd = ctrl.step(0.0, None, np.zeros(2))
    assert cmd.status == "waiting: frame missing" and not cmd.stopped


def test_bad_construction_is_refused():
    sc = load_scenario(SIMS / "ib_polar.toml")
    est = Estimator(sc.sensor)
    stepper = _controller(sc, None).stepper
    with pytest.raises(ValueError, match="period"):
        RuntimeController(est, 0.0, stepper)
    with pytest.raises(ValueError, match="hold_s"):
        SafetyParams(hold_s=-1.0)
    with pytest.raises(ValueError, match=r"safety\.hold_s = -1"):
        load_scenario(SIMS / "ib_polar.toml", {"safety.hold_s": -1.0})


def test_the_record_grows():
    rec = StepRecord(2)
    rec.reserve(5)
    assert rec.capacity == 8 and rec.N.shape == (8, 8) and np.isnan(rec.nis).all()


def test_the_readme_ros2_recipe_runs_with_stand_ins_for_ros(tmp_path, monkeypatch):
    """The README's rclpy node, with stand-ins for rclpy and the message packages
    (not installable here), on rendered images: it publishes the controller's
    commands at each timer tick and names a missing frame."""
    import sys
    import types

    from tt1d_ctrl.sim.rendered_sensor import RenderedSensor
    from tt1d_ctrl.vision.camera_params import CameraParams

    text = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    start = text.index("## On a robot (ROS 2)")
    start = text.index("```python", start) + len("```python")
    recipe = text[start : text.index("```", start)]

    class Stamp:
        def __init__(self, ns):
            self.nanoseconds = ns

        def to_msg(self):
            return self.nanoseconds

    class Node:
        clock_ns = 0

        def __init__(self, name):
            self.timer, self.published, self.warnings = None, [], []

        def create_subscription(self, *args):
            return None

        def create_publisher(self, *args):
            return types.SimpleNamespace(publish=self.published.append)

        def create_timer(self, period, fn):
            self.timer = fn

        def get_clock(self):
            return types.SimpleNamespace(now=lambda: Stamp(Node.clock_ns))

        def get_logger(self):
            return types.SimpleNamespace(warn=self.warnings.append)

    def msg():
        ns = types.SimpleNamespace
        return ns(header=ns(stamp=None, frame_id=""), twist=ns(
            linear=ns(x=0.0), angular=ns(z=0.0)))  # fmt: skip

    stubs = {
        "rclpy": types.ModuleType("rclpy"),
        "rclpy.node": types.SimpleNamespace(Node=Node),
        "cv_bridge": types.SimpleNamespace(
            CvBridge=lambda: types.SimpleNamespace(imgmsg_to_cv2=lambda m, enc: m)
        ),
        "geometry_msgs.msg": types.SimpleNamespace(TwistStamped=msg),
        "nav_msgs.msg": types.SimpleNamespace(Odometry=object),
        "sensor_msgs.msg": types.SimpleNamespace(Image=object),
    }
    for name, module in stubs.items():
        monkeypatch.setitem(sys.modules, name, module)
    sc = load_scenario(SIMS / "paper_ib_rendered.toml")
    camera = CameraParams(mode="rendered")
    x0 = np.array(sc.robot.x0)
    sensor = RenderedSensor(sc.scene.landmarks(), x0, camera, sc.sensor)
    cam = sensor.camera
    calib = tmp_path / "omnidir.npz"
    np.savez(calib, K=cam.K, xi=np.array([[cam.xi]]), D=cam.D[None, :],
             image_size=np.array(cam.image_size))  # fmt: skip
    target = sensor.renderer.render(np.zeros(3)).image
    first = sensor.renderer.render(x0).image
    scope: dict = {}
    exec(compile(recipe, "README.md", "exec"), scope)
    node = scope["Tt1dNode"](
        target, first, calibration=str(calib), scenario=str(SIMS / "ib_polar.toml")
    )
    epoch = 1_700_000_000 * 10**9  # a ROS clock: nanoseconds since 1970
    for k in range(12):  # the straight bootstrap, then the polar law
        Node.clock_ns = epoch + k * 10**8
        pose = x0 + np.array([0.0, 0.01 * k, 0.0])
        node.on_image(sensor.renderer.render(pose).image)
        ns = types.SimpleNamespace
        twist = ns(linear=ns(x=0.1), angular=ns(z=0.0))
        node.on_odom(ns(twist=ns(twist=twist)))
        node.timer()
    assert len(node.published) == 12
    assert node.published[0].twist.linear.x == pytest.approx(0.1)  # bootstrap
    Node.clock_ns = epoch + 12 * 10**8
    node.timer()  # no new frame since the last tick
    assert node.warnings[-1] == "holding: frame missing"


def test_any_clock_the_laws_start_at_the_first_step(monkeypatch):
    """A ROS clock (seconds since the epoch) gives the same commands as the run's.

    Float seconds near 1.7e9 resolve 2.4e-7 s: the sliding-mode law's time-based
    references then move its commands by up to 3.7e-8 (measured; the polar and PB
    laws' commands come out identical), hence 1e-7.
    """
    for name in ("ib_polar", "paper_pb", "paper_ib"):
        sc = load_scenario(SIMS / f"{name}.toml").with_overrides(duration=6.0)
        res, seen = _recorded(monkeypatch, sc)
        m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
        ctrl = _controller(sc, (m.sensor.theta1, m.sensor.theta3))
        period = 1.0 / sc.ib.rate if sc.scheme == "ib" else sc.pb.Ts
        for k, obs in enumerate(seen):
            odo = res.u[k - 1] if k > 0 else np.zeros(2)
            cmd = ctrl.step(1.7e9 + k * period, obs, odo)
            assert cmd.status == "ok", (name, cmd.status)
            lim = [sc.robot.v_max, sc.robot.omega_max]
            np.testing.assert_allclose(np.clip([cmd.v, cmd.omega], np.negative(lim),
                                               lim), res.u[k], atol=1e-7)  # fmt: skip


def test_holds_scale_with_the_period_and_odometry_is_checked():
    sc = load_scenario(SIMS / "paper_pb.toml")
    assert SafetyParams().resolved(0.5) == (1.25, 5.0)
    with pytest.raises(ValueError, match="shorter than max_gap_s"):
        SafetyParams(hold_s=2.0, max_gap_s=1.0).resolved(0.1)
    sc = load_scenario(SIMS / "ib_polar.toml")
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
    ctrl = _controller(sc, (m.sensor.theta1, m.sensor.theta3))
    pose = np.array(sc.robot.x0)
    assert ctrl.step(0.0, m(pose), np.zeros(2)).status == "ok"
    same = ctrl.step(0.0, m(pose), np.zeros(2))  # a repeated frame: no step due
    assert same.status == "ok: between control periods"
    bad = ctrl.step(0.1, m(pose), np.array([np.nan, 0.0]))
    assert bad.status.startswith("holding: odometry") and not bad.stopped


def test_a_non_finite_command_stops_the_robot():
    """A law that returns NaN (it should not) is never sent: stopped, with why."""
    sc = load_scenario(SIMS / "ib_polar.toml")
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
    ctrl = _controller(sc, (m.sensor.theta1, m.sensor.theta3))
    ctrl._step = lambda k, t, obs: np.array([np.nan, 0.0])  # a broken law
    cmd = ctrl.step(0.0, m(np.array(sc.robot.x0)), np.zeros(2))
    assert cmd.stopped and (cmd.v, cmd.omega) == (0.0, 0.0)
    assert "non-finite command" in cmd.status


def _still(sc=None):
    """A polar-law controller, its measure and the start pose (the robot standing
    still: the bootstrap lasts 9.4 s, so every good frame steps or is between)."""
    sc = sc or load_scenario(SIMS / "ib_polar.toml")
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
    return _controller(sc, (m.sensor.theta1, m.sensor.theta3)), m, np.array(sc.robot.x0)


def test_frames_faster_than_the_period_do_not_step_the_law():
    # A 30 Hz camera under the 10 Hz law: the frames between two periods keep the
    # last command (status BETWEEN, not a fault); the law steps on the period grid,
    # at every third frame.
    from tt1d_ctrl.runtime.controller import BETWEEN

    ctrl, m, pose = _still()
    stepped = []
    for j in range(91):  # 0 to 3 s
        cmd = ctrl.step(j / 30, m(pose), np.zeros(2))
        assert cmd.status in ("ok", BETWEEN), cmd.status
        stepped.append(cmd.status == "ok")
    assert np.flatnonzero(stepped).tolist() == list(range(0, 91, 3))
    last = cmd
    # the frame nearest the due time steps (3.09 is nearer 3.1 than 3.09 + 1/30)
    cmd = ctrl.step(3.05, m(pose), np.zeros(2))
    assert cmd.status == BETWEEN and (cmd.v, cmd.omega) == (last.v, last.omega)
    assert ctrl.step(3.09, m(pose), np.zeros(2)).status == "ok" and ctrl.k == 32
    assert ctrl.step(3.12, m(pose), np.zeros(2)).status == BETWEEN  # 3.2 is due
    # a missing frame between two periods is no fault (no step was due)
    assert ctrl.step(3.15, None, np.zeros(2)).status == BETWEEN


@pytest.mark.parametrize("rate_hz", [12.0, 9.0, 7.0])
def test_steps_and_coasts_account_for_the_time_at_any_camera_rate(rate_hz):
    # The review: the periods coasted through were counted from the time between
    # steps, not from the grid's slots: a 12 Hz camera, stepping at every slot,
    # coasted an extra period every 0.17 s gap (24 s of motion in 20 s). Now each of
    # the grid's periods is either stepped or coasted, once.
    ctrl, m, pose = _still()
    coasted = []
    coast = ctrl._coast
    ctrl._coast = lambda u, periods: (coasted.append(periods), coast(u, periods))
    n = int(8.0 * rate_hz)  # 8 s of frames
    for j in range(n + 1):
        cmd = ctrl.step(j / rate_hz, m(pose), np.zeros(2))
        assert is_ok(cmd.status), cmd.status
    slots = round((n / rate_hz) / 0.1)  # the grid period of the last frame
    assert ctrl.k + sum(coasted) == slots + 1
    assert ctrl.k == min(n + 1, slots + 1)  # one step a period at most


@pytest.mark.parametrize("epoch", [0.0, 1.7e9])
@pytest.mark.parametrize("jitter", ["uniform", "alternating"])
def test_a_camera_at_the_laws_rate_steps_at_every_frame_within_its_jitter(
    epoch, jitter
):
    # A 10 Hz camera under the 10 Hz law, timestamps jittered by up to 25 ms either
    # way (a quarter period), on a clock since 1970 or from 0: every frame
    # steps the law. The review: with the last interval's half as the margin,
    # alternating +-26 ms kept every other frame as between periods (the law at
    # 5 Hz); the margin is half a period for a camera at the law's rate (the mean
    # of its last intervals).
    ctrl, m, pose = _still()
    if jitter == "uniform":
        e = np.random.default_rng(1).uniform(-0.025, 0.025, 90)
    else:  # the worst: frames a half period apart in turn (at 25 ms, a tie)
        e = -0.0249 * (-1.0) ** np.arange(90)
    for k in range(90):
        cmd = ctrl.step(epoch + 0.1 * k + e[k], m(pose), np.zeros(2))
        assert cmd.status == "ok", (k, cmd.status)
    assert ctrl.k == 90


@pytest.mark.parametrize("rate_hz", [10.01, 9.99, 10.0001, 10.5, 9.5])
def test_a_camera_slightly_off_the_laws_rate_steps_at_nearly_every_frame(rate_hz):
    # The review: with the grid fixed at the first frame, a camera 1e-4 off the
    # law's rate drifted until its frames sat at the middle of a period, where +-3
    # ms of jitter sent them to alternate periods (26 of 100 frames lost in 10 s).
    # The grid follows the frames' phase (and, 5 % off, their drift: following the
    # phase alone wasted about a frame in 20 beyond the inherent ones at 10.5 or
    # 9.5 Hz): 3000 frames with +-20 ms of jitter step the law at every frame but
    # one a period of accumulated drift (the faster camera's frame in excess waits,
    # the slower one's missing period is coasted), and steps and coasts account for
    # the time within a period and a half (the phase, under one, and rounding).
    ctrl, m, pose = _still()
    ctrl._step = lambda k, t, obs: np.zeros(2)  # a law without state, any duration
    coasted = []
    ctrl._coast = lambda u, periods: coasted.append(periods)
    n = 3000
    e = np.random.default_rng(2).uniform(-0.02, 0.02, n)
    t = np.arange(n) / rate_hz + e
    obs = m(pose)
    statuses = [ctrl.step(float(tk), obs, np.zeros(2)).status for tk in t]
    assert set(statuses) <= {"ok", "ok: between control periods"}
    drift = abs(t[-1] - t[0] - (n - 1) * 0.1) / 0.1  # periods of drift: 3 ... 158
    waited = statuses.count("ok: between control periods")
    assert waited + sum(coasted) <= math.ceil(drift) + 1
    assert abs(ctrl.k + sum(coasted) - ((t[-1] - t[0]) / 0.1 + 1)) < 1.5


def test_dropped_frames_are_coasted_through_once_and_read_as_no_drift():
    # A 10 Hz camera dropping every 10th frame, +-20 ms of jitter: each dropped
    # frame's period is coasted through once and no frame waits. A mean interval
    # with a dropped frame in it (1.125 period, read into the 10 % band by jitter)
    # taken as drift ran the grid off: 169 waits and 168 extra coasts.
    ctrl, m, pose = _still()
    ctrl._step = lambda k, t, obs: np.zeros(2)
    coasted = []
    ctrl._coast = lambda u, periods: coasted.append(periods)
    n = 3000
    t = 0.1 * np.arange(n) + np.random.default_rng(2).uniform(-0.02, 0.02, n)
    kept = [k for k in range(n) if k % 10 != 9]
    obs = m(pose)
    statuses = [ctrl.step(float(t[k]), obs, np.zeros(2)).status for k in kept]
    assert set(statuses) == {"ok"}
    assert sum(coasted) == n - len(kept) - (1 if (n - 1) % 10 == 9 else 0)


def test_the_clock_going_back_between_periods_stops_the_robot():
    # The review: only the last step's time was compared, so a frame earlier than
    # the last frame, but later than the last step, read as between periods.
    ctrl, m, pose = _still()
    assert ctrl.step(0.0, m(pose), np.zeros(2)).status == "ok"
    assert ctrl.step(0.06, m(pose), np.zeros(2)).status.startswith("ok")
    back = ctrl.step(0.02, m(pose), np.zeros(2))
    assert back.stopped and "the clock went from 0.06 s to 0.02 s" in back.status


@pytest.mark.parametrize("limits", [(0.5,), (0.5, 1.0, 2.0), (0.5, math.inf)])
def test_limits_are_two_finite_positive_numbers(limits):
    sc = load_scenario(SIMS / "ib_polar.toml")
    est = Estimator(sc.sensor, seed=0, views=(np.zeros(6), np.ones(6)))
    with pytest.raises(ValueError, match="expected \\(v_max, omega_max\\), two"):
        RuntimeController(est, 0.1, _controller(sc, None).stepper, limits=limits)


def test_a_pb_law_at_half_a_second_steps_twice_a_second_on_10_hz_frames():
    # The audit's replay: a PB scenario (Ts = 0.5 s) over frames at 10 Hz predicted
    # and stepped law (13) at every frame, five times too often.
    sc = load_scenario(SIMS / "paper_pb.toml")
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), sc.pb.Ts)
    ctrl = _controller(sc, (m.sensor.theta1, m.sensor.theta3))
    pose = np.array(sc.robot.x0)
    stepped = []
    for k in range(21):  # 0 to 2 s
        k_before = ctrl.k
        cmd = ctrl.step(0.1 * k, m(pose), np.zeros(2))
        assert not cmd.stopped, cmd.status
        stepped.append(ctrl.k > k_before)
    assert np.flatnonzero(stepped).tolist() == [0, 5, 10, 15, 20]


def test_commands_are_clipped_to_the_robots_limits():
    # A robot's controller sends nothing its base cannot execute: the scenario's
    # v_max and omega_max bound the commands (the replay's exceeded omega_max); the
    # simulator's actuators clip the same way, so its runs are unchanged.
    sc = load_scenario(SIMS / "ib_polar.toml").with_overrides(
        robot__v_max=0.15, robot__omega_max=0.1
    )
    m = simulation.Measure(sc, sc.camera1(), np.random.default_rng(0), 0.1)
    views = (m.sensor.theta1, m.sensor.theta3)
    clipped = _controller(sc, views)
    assert clipped.limits == (0.15, 0.1)
    free = _controller(sc, views)
    free.limits = None
    pose = np.array(sc.robot.x0)
    asked = []
    for k in range(60):
        obs, t = m(pose), 0.1 * k
        a, b = clipped.step(t, obs, np.zeros(2)), free.step(t, obs, np.zeros(2))
        assert a.status == b.status == "ok", (a.status, b.status)
        assert a.v == min(max(b.v, -0.15), 0.15)
        assert a.omega == min(max(b.omega, -0.1), 0.1)
        asked.append((abs(b.v), abs(b.omega)))
        heading = np.array([-math.sin(pose[2]), math.cos(pose[2]), 0.0])
        pose = pose + 0.1 * a.v * heading + [0.0, 0.0, 0.1 * a.omega]
    v_asked, w_asked = np.max(asked, axis=0)
    assert v_asked > 0.15 and w_asked > 0.1  # the law asked for more than the limits
