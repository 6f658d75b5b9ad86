"""The pure parts of honest status and supervision: staleness, rates that fall, the restart
schedule, and how a duplicate instance is named and broken off."""

from __future__ import annotations

import pytest

from schemas.pose import People2D
from services.pointer.manifest import MANIFEST as POINTER
from services.runtime.manifest import Declared, KeyUse, Policy
from services.runtime.meters import RateMeter
from services.runtime.restart import FINAL_CODES, RestartPolicy, Restarts
from services.runtime.staleness import Staleness, describe
from services.runtime.unique import Instance, duplicate_message, instance_of, leaves_on_tie
from settings import load_settings

PEOPLE = "deixis/demo/pose/cam0/people"


def test_a_stream_is_not_stale_before_its_first_sample() -> None:
    s = Staleness(floor_s=0.2, periods=5)
    s.watch(PEOPLE)
    assert s.stale(now=1000.0) == {}


def test_a_silent_stream_is_stale_with_its_age_and_fresh_again_on_a_sample() -> None:
    s = Staleness(floor_s=5 / 30, periods=5)
    s.watch(PEOPLE)
    for i in range(10):
        s.seen(PEOPLE, now=i / 30)
    last = 9 / 30
    assert s.stale(now=last + 0.1) == {}
    assert s.stale(now=last + 0.5) == {PEOPLE: pytest.approx(0.5)}
    s.seen(PEOPLE, now=last + 0.6)
    assert s.stale(now=last + 0.65) == {}


def test_a_stream_slower_than_the_camera_is_judged_by_its_own_rate() -> None:
    s = Staleness(floor_s=5 / 30, periods=5)
    s.watch(PEOPLE)
    for i in range(10):
        s.seen(PEOPLE, now=i * 0.5)  # 2 Hz: pose on a slow CPU
    assert s.limit_s(PEOPLE) == pytest.approx(2.5)
    assert s.stale(now=4.5 + 2.0) == {}
    assert PEOPLE in s.stale(now=4.5 + 3.0)


def test_unwatched_keys_are_ignored() -> None:
    s = Staleness(floor_s=0.1, periods=5)
    s.seen("deixis/demo/speech/transcript", now=0.0)
    assert s.stale(now=100.0) == {} and s.watched == []


def test_describe_names_key_and_age() -> None:
    assert describe({PEOPLE: 2.345}) == f"no sample on {PEOPLE} for 2.3 s"
    assert describe({}) == ""


def test_the_default_threshold_is_five_frame_periods() -> None:
    s = load_settings(None, [], environ={})
    assert s.health.stale_after_s(s.camera.fps) == pytest.approx(5 / s.camera.fps)
    fixed = load_settings(None, ["health.stale_s=2"], environ={})
    assert fixed.health.stale_after_s(30.0) == 2.0


def test_the_pointers_people_and_frames_are_streams_its_workspace_is_not() -> None:
    s = load_settings(None, [], environ={})
    people = POINTER.match(
        Declared("subscribe", PEOPLE, People2D.schema_name, Policy.LATEST, 1), "demo", s
    )
    assert people is not None and people.stream
    assert {u.template for u in POINTER.uses if u.stream} == {
        "deixis/{cell}/pose/{cam}/people",
        "deixis/{cell}/camera/{cam}/frame",
    }
    with pytest.raises(ValueError, match="only a subscription"):
        KeyUse("publish", "deixis/{cell}/x", stream=True)


def test_a_rate_falls_to_zero_when_events_stop() -> None:
    r = RateMeter(window_s=2.0)
    for i in range(61):
        r.tick(now=i / 30)
    assert r.rate(now=2.0) == pytest.approx(30.0, rel=0.05)
    assert r.rate(now=3.0) < 20.0  # a second of silence shows at once, not frozen at 30
    assert r.rate(now=4.5) == 0.0


def test_restarts_back_off_from_half_a_second_doubling_to_eight() -> None:
    r = Restarts()
    delays = [r.after_exit(-9, ran_s=1.0).delay_s for _ in range(5)]
    assert delays == [0.5, 1.0, 2.0, 4.0, 8.0]
    assert RestartPolicy().delay_s(9) == 8.0


def test_a_long_run_resets_the_backoff() -> None:
    r = Restarts()
    for _ in range(3):
        r.after_exit(1, ran_s=0.5)
    d = r.after_exit(1, ran_s=60.0)
    assert d.restart and d.delay_s == 0.5 and r.count == 4


def test_dying_right_at_every_start_is_given_up_on() -> None:
    r = Restarts(RestartPolicy(burst=3))
    assert all(r.after_exit(1, ran_s=0.2).restart for _ in range(3))
    d = r.after_exit(1, ran_s=0.2)
    assert not d.restart and "4 times in a row" in d.reason


@pytest.mark.parametrize("code", sorted(FINAL_CODES))
def test_config_errors_and_missing_hardware_are_not_restarted(code: int) -> None:
    d = Restarts().after_exit(code, ran_s=100.0)
    assert not d.restart and f"exit {code}" in d.reason


def test_a_service_that_ended_by_itself_is_not_restarted_nor_a_failure() -> None:
    d = Restarts().after_exit(0, ran_s=3.0)
    assert not d.restart and d.reason == ""


def test_an_instance_is_named_by_pid_and_host() -> None:
    assert instance_of("deixis/demo/@alive/pose/cell-pc-2-4711") == "cell-pc-2-4711"
    assert Instance.of("cell-pc-2-4711") == Instance("cell-pc-2", "4711")
    text = duplicate_message("pose", "demo", "vm-200", ["pc1-100"])
    assert "pid 100 on pc1" in text and "pid 200 on vm" in text and "--name" in text


def test_of_two_twins_exactly_one_leaves() -> None:
    a, b = "vm-1234", "vm-999"
    assert leaves_on_tie(a, b) != leaves_on_tie(b, a)
