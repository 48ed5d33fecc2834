"""The runtime controller's parts alone: the period grid (times in, decisions out)
and the watchdog (faults, holds and stops)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tt1d_ctrl.runtime.controller import BETWEEN, Command, Status, is_ok
from tt1d_ctrl.runtime.grid import PeriodGrid, Slot
from tt1d_ctrl.runtime.observation import Bearings
from tt1d_ctrl.runtime.watchdog import Verdict, Watchdog

PERIOD = 0.1  # s: a law at 10 Hz


def _run(times, period=PERIOD):
    """Feed frame times to a fresh grid as the controller does.

    Returns the grid and, a frame each, ``(due, slot or None, phase before, phase
    after)``.
    """
    grid = PeriodGrid(period)
    out = []
    for t in times:
        t = float(t)
        grid.add_frame(t)
        before = grid.phase
        slot = None
        if grid.is_due(t):
            slot = grid.slot(t)
            grid.fill(t, slot)
        out.append((slot is not None, slot, before, grid.phase))
    return grid, out


def test_a_camera_at_the_laws_rate_fills_every_period_within_its_jitter(rng):
    # 10 Hz frames jittered by up to a quarter period either way: each frame is
    # due and fills its own period k, none missed.
    n = 1000
    t = PERIOD * np.arange(n) + rng.uniform(-0.024, 0.024, n)
    grid, out = _run(t)
    assert all(due for due, *_ in out)
    assert [s.index for _, s, *_ in out] == list(range(n))
    assert all(s.missed == 0 for _, s, *_ in out)
    assert out[0][1] == Slot(0, 0, 0.0)  # the laws' clock starts at the first step
    assert grid.t0 == t[0] and grid.last_step == t[-1]
    assert abs(grid.phase) < 0.5 * PERIOD


def test_a_repeated_frame_adds_no_interval():
    grid = PeriodGrid(PERIOD)
    for t in (0.0, 0.1, 0.1, 0.1, 0.2):
        grid.add_frame(t)
    assert grid.interval == pytest.approx(0.1, abs=1e-12)
    assert grid.last_frame == 0.2 and grid.last_step is None


def test_a_faster_camera_steps_once_a_period_at_the_frame_nearest_due():
    # 30 Hz under 10 Hz: every third frame is due, filling the periods in turn.
    grid, out = _run(np.arange(91) / 30)
    due = [k for k, (d, *_) in enumerate(out) if d]
    assert due == list(range(0, 91, 3))
    assert [out[k][1].index for k in due] == list(range(31))
    assert grid.due == pytest.approx(3.1, abs=1e-9)
    # 3.05 is nearer 3.0 than 3.1: between; 3.09 is within a half frame: due
    grid.add_frame(3.05)
    assert not grid.is_due(3.05)
    grid.add_frame(3.09)
    assert grid.is_due(3.09) and grid.slot(3.09).index == 31


def test_a_slower_camera_fills_the_nearest_period_and_misses_the_others():
    # 7 Hz under 10 Hz: every frame is due; it fills its nearest period, and the
    # periods between are missed (for the controller to coast through), so that
    # steps and missed periods together count every period once.
    n = 57  # 8 s
    t = np.arange(n) / 7.0
    grid, out = _run(t)
    assert all(due for due, *_ in out)
    index = [s.index for _, s, *_ in out]
    assert index == [round(10 * j / 7) for j in range(n)]
    assert [s.missed for _, s, *_ in out] == [0, *(np.diff(index) - 1).tolist()]
    assert n + sum(s.missed for _, s, *_ in out) == index[-1] + 1
    assert grid.phase == 0.0  # a camera off the law's rate: the grid stays put
    np.testing.assert_allclose(
        [s.since_start for _, s, *_ in out], t - t[0], rtol=0, atol=1e-12
    )


def test_a_tie_within_round_off_goes_to_the_earlier_period():
    grid = PeriodGrid(PERIOD)
    grid.add_frame(0.0)
    grid.fill(0.0, grid.slot(0.0))
    t = 0.55 + 1e-12  # halfway between periods 5 and 6, but for round-off
    assert math.ceil((t - grid.t0) / PERIOD - 0.5) == 6  # past the tie, just
    grid.add_frame(t)
    assert grid.is_due(t)
    assert grid.slot(t) == Slot(5, 4, t)  # the earlier; periods 1 to 4 missed
    assert grid.slot(t + 1e-6).index == 6  # past the tie: the later
    assert grid.slot(0.04) == Slot(1, 0, 0.04)  # nearer period 0: at least the next


@pytest.mark.parametrize(("rate_hz", "waits"), [(10.5, True), (9.5, False)])
def test_a_grid_a_whole_period_off_is_moved_back_by_a_period(rate_hz, waits):
    # 5 % off the law's rate, the grid follows the frames' drift until it is a
    # whole period off its start, then moves back by one: for a faster camera the
    # next frame waits, for a slower one the next step misses one period. One such
    # move a period of drift, and nothing else waits or is missed.
    n = 3000
    t = np.arange(n) / rate_hz
    _, out = _run(t)
    phase = np.array([after for *_, after in out])
    assert np.all(np.abs(phase) < PERIOD)
    moves = [
        k
        for k, (_, _, before, after) in enumerate(out)
        if abs(after - before) > 0.5 * PERIOD
    ]
    drift = abs(t[-1] - t[0] - (n - 1) * PERIOD) / PERIOD  # 142.9 or 157.9
    assert math.floor(drift) - 1 <= len(moves) <= math.ceil(drift)
    for k in moves:
        jump = out[k][3] - out[k][2]
        assert abs(abs(jump) - PERIOD) < 0.1 * PERIOD  # by a period, less a step
        assert (jump > 0) == waits  # faster: phase wraps up; slower: down
    not_due = [k for k, (d, *_) in enumerate(out) if not d]
    missed = [k for k, (_, s, *_) in enumerate(out) if s is not None and s.missed]
    after = [k + 1 for k in moves if k + 1 < n]
    if waits:
        assert not_due == after and missed == []
    else:
        assert missed == after and not_due == []
        assert all(out[k][1].missed == 1 for k in missed)


def test_a_fault_holds_then_stops_after_hold_s():
    dog = Watchdog(hold_s=0.25, max_gap_s=1.0)
    wait = dog.on_fault(0.0, "frame missing", None)  # before the first step
    assert wait == Verdict(Status.WAITING, "frame missing")
    assert wait.status == "waiting: frame missing" and dog.stopped is None
    hold = dog.on_fault(1.25, "frame missing", 1.0)  # 0.25 s: still held
    assert hold.kind is Status.HOLDING and hold.status == "holding: frame missing"
    assert dog.stopped is None
    stop = dog.on_fault(1.3, "frame missing", 1.0)
    assert stop.kind is Status.STOPPED
    assert stop.status == "stopped: frame missing, for 0.3 s"
    assert dog.stopped is stop  # latched


def test_the_clock_going_backwards_or_not_finite_stops():
    dog = Watchdog(0.25, 1.0)
    assert dog.clock(0.0, None, None) is None  # the first frame
    assert dog.clock(1.0, 1.0, 0.9) is None  # a repeated frame
    back = dog.clock(0.9, 1.0, 0.8)
    assert back is not None and back.kind is Status.STOPPED
    assert back.status == "stopped: the clock went from 1.0 s to 0.9 s"
    assert dog.stopped is back
    assert Watchdog(0.25, 1.0).clock(math.nan, None, None).kind is Status.STOPPED
    assert Watchdog(0.25, 1.0).clock(math.inf, 0.0, 0.0).kind is Status.STOPPED


def test_a_gap_beyond_max_gap_s_stops():
    dog = Watchdog(0.25, 1.0)
    assert dog.clock(2.0, 1.9, 1.0) is None  # exactly max_gap_s: still on
    assert dog.stopped is None
    late = dog.clock(2.5, 1.9, 1.0)
    assert late.kind is Status.STOPPED and dog.stopped is late
    assert late.status.startswith("stopped: no step for 1.5 s (more than max_gap_s")


def test_bad_odometry_is_a_fault_named_as_given():
    dog = Watchdog(0.25, 1.0)
    good = Bearings(np.zeros(6))
    assert dog.fault(good, np.zeros(2), np.zeros(2)) is None
    for u in ([math.nan, 0.0], [0.0, math.inf], [0.0, 0.0, 0.0]):
        fault = dog.fault(good, np.array(u, dtype=float), u)
        assert fault == f"odometry {u!r}: expected two finite numbers (m/s, rad/s)"
    # the odometry's fault is said over the frame's
    assert dog.fault(None, np.array([math.nan, 0.0]), None).startswith("odometry")
    assert dog.fault(None, np.zeros(2), None) == "frame missing"
    assert dog.fault(Bearings(np.full(6, np.nan)), np.zeros(2), None) == (
        "bearings not finite, or not 1-D"
    )


def test_statuses_are_an_enum_writing_the_same_lines():
    assert BETWEEN == "ok: between control periods" and type(BETWEEN) is str
    assert Status.OK.line() == "ok" and Status.BETWEEN.line("x") == BETWEEN
    assert Status.HOLDING.line("frame missing") == "holding: frame missing"
    for line, kind in [
        ("ok", Status.OK),
        (BETWEEN, Status.BETWEEN),
        ("waiting: frame missing", Status.WAITING),
        ("holding: odometry [nan]: expected", Status.HOLDING),
        ("stopped: no step for 2.1 s", Status.STOPPED),
    ]:
        assert Status.of(line) is kind
        assert Command(0.0, 0.0, 0.0, line).kind is kind
        assert is_ok(line) == (kind in (Status.OK, Status.BETWEEN))
    with pytest.raises(ValueError):
        Status.of("fine")
