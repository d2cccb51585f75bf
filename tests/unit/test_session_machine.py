"""The live session's state machine alone (backend/runner/session_machine.py): no threads, servers or store.

Each test walks the machine through events with explicit times and checks the state it reaches and what it
decides about a running trial; illegal events are refused with IllegalTransition naming the action and state.
"""

from __future__ import annotations

import pytest

from backend.db.models import TrialStatus
from backend.runner.session_machine import (
    DISK_FULL,
    PAGE_CLOSED,
    SERVO_DIED,
    IllegalTransition,
    SessionError,
    SessionMachine,
    TrialFacts,
    at_start,
)
from device.contract import SessionState as S

PATH, TARGET = "path", "target"
QUIET = TrialFacts(done=False, failed=False, store_full=False, age=1.0)


def running(kinds=(PATH, PATH, TARGET), now: float = 0.0) -> SessionMachine:
    """A started machine whose first trial runs (a path: end 1 chosen)."""
    m = SessionMachine(list(kinds), rest_s=60.0)
    m.start()
    if m.kind == PATH:
        m.begin()
        m.to_start(1, now)
    else:
        m.to_start(None, now)
    m.trial_started()
    return m


def test_a_protocol_runs_through_rest_to_completed():
    m = running()
    assert (m.state, m.start_end) == (S.RUNNING, 1)
    m.trial_ended(11, TrialStatus.COMPLETED)
    assert m.after_completed(5.0) == S.INSTRUCTIONS and m.next_index == 1 and not m.first_of_block()
    m.begin()
    m.to_start(0, 6.0)
    m.trial_started()
    m.trial_ended(12, TrialStatus.COMPLETED)
    assert m.after_completed(10.0) == S.REST and m.rest_remaining(40.0) == pytest.approx(30.0)
    m.tick(69.9)
    assert m.state == S.REST
    m.tick(70.0)  # the rest ran out: the target block's instructions
    assert m.state == S.INSTRUCTIONS and m.kind == TARGET and m.first_of_block()
    m.to_start(None, 71.0)  # a target trial starts at the centre: no end to choose
    m.trial_started()
    m.trial_ended(13, TrialStatus.COMPLETED)
    assert m.after_completed(80.0) == S.COMPLETED and m.finished
    assert m.checkpoint() == {"next_index": 3, "completed": [11, 12, 13], "interrupted": [], "rest_s": 60.0}


def test_an_unfinished_trial_is_rerun_at_the_same_item():
    m = running()
    m.trial_ended(21, TrialStatus.INTERRUPTED)
    m.rerun()
    assert (m.state, m.next_index, m.interrupted, m.completed) == (S.INSTRUCTIONS, 0, [21], [])


@pytest.mark.parametrize(
    ("facts", "status", "reason"),
    [
        (TrialFacts(done=True, failed=True, store_full=True, age=99.0), TrialStatus.COMPLETED, None),  # done first
        (TrialFacts(done=False, failed=True, store_full=True, age=99.0), TrialStatus.INTERRUPTED, DISK_FULL),
        (
            TrialFacts(done=False, failed=True, store_full=False, age=99.0),
            TrialStatus.ABORTED,
            "max trial length (30 s)",
        ),
        (TrialFacts(done=False, failed=True, store_full=False, age=1.0), TrialStatus.INTERRUPTED, SERVO_DIED),
    ],
)
def test_the_monitor_verdict_on_a_running_trial(facts, status, reason):
    end = running().watch(facts, 1.0, max_trial_s=30.0, grace_s=2.0, connected=True)
    assert end is not None and (end.status, end.reason, end.page_gone) == (status, reason, False)
    assert running().watch(QUIET, 1.0, max_trial_s=30.0, grace_s=2.0, connected=True) is None


def test_a_page_lost_abruptly_has_the_grace_then_the_trial_ends():
    m = running()
    assert m.page_lost(10.0, closed=False, grace_s=2.0) is None and m.lost_since == 10.0
    assert m.watch(QUIET, 11.9, max_trial_s=30.0, grace_s=2.0, connected=False) is None
    assert m.watch(QUIET, 12.5, max_trial_s=30.0, grace_s=2.0, connected=True) is None  # a page is back
    end = m.watch(QUIET, 12.5, max_trial_s=30.0, grace_s=2.0, connected=False)
    assert end is not None and end.page_gone and "no reconnection within 2 s" in (end.reason or "")
    m.trial_ended(31, end.status)
    m.lost_ended(31)
    back = m.page_back(20.0)  # the page comes back later: the loss's full length, and the trial it ended
    assert back is not None and (back.lost_s, back.in_trial, back.ended_trial) == (10.0, False, 31)
    assert m.page_back(21.0) is None and m.state == S.INSTRUCTIONS


def test_a_page_back_within_the_grace_keeps_the_trial():
    m = running()
    m.page_lost(10.0, closed=False, grace_s=2.0)
    back = m.page_back(11.0)
    assert back is not None and (back.lost_s, back.in_trial, back.ended_trial) == (1.0, True, None)
    assert m.state == S.RUNNING and m.lost_since is None


def test_a_closed_page_ends_the_trial_now_and_outside_a_trial_changes_nothing():
    m = running()
    end = m.page_lost(10.0, closed=True, grace_s=2.0)
    assert end is not None and (end.status, end.reason) == (TrialStatus.INTERRUPTED, PAGE_CLOSED)
    no_grace = running().page_lost(10.0, closed=False, grace_s=0.0)
    assert no_grace is not None and no_grace.status == TrialStatus.INTERRUPTED
    idle = SessionMachine([PATH])
    assert idle.page_lost(1.0, closed=True, grace_s=2.0) is None and idle.lost_since is None


def test_pause_and_resume_keep_the_rest_left():
    m = running(kinds=(PATH, TARGET))
    m.trial_ended(1, TrialStatus.COMPLETED)
    m.after_completed(0.0)  # a 60 s rest until t = 60
    m.pause(20.0)
    assert (m.state, m.paused_from, m.rest_remaining(1000.0)) == (S.PAUSED, S.REST, 40.0)
    m.resume(100.0)
    assert m.state == S.REST and m.rest_until == 140.0 and m.to_start_since == 100.0
    m.pause(110.0)
    m.skip_rest()  # also from a pause during the rest
    assert m.state == S.INSTRUCTIONS


def test_pausing_a_running_trial_resumes_at_its_instructions():
    m = running()
    m.trial_ended(1, TrialStatus.ABORTED)
    m.pause(3.0)
    m.resume(4.0)
    assert m.state == S.INSTRUCTIONS and m.next_index == 0


@pytest.mark.parametrize(
    ("state", "event", "message"),
    [
        (S.WAITING, lambda m: m.pause(0.0), "cannot pause: the session is waiting"),
        (S.WAITING, lambda m: m.begin(), "cannot begin: the session is waiting"),
        (S.INSTRUCTIONS, lambda m: m.start(), "cannot start: the session is instructions"),
        (S.INSTRUCTIONS, lambda m: m.resume(0.0), "cannot resume: the session is instructions"),
        (S.INSTRUCTIONS, lambda m: m.skip_rest(), "cannot skip the rest: the session is instructions"),
        (S.INSTRUCTIONS, lambda m: m.check_end(0), "cannot choose a start: the session is instructions"),
        (S.INSTRUCTIONS, lambda m: m.trial_started(), "cannot start a trial: the session is instructions"),
        (S.INSTRUCTIONS, lambda m: m.trial_ended(1, TrialStatus.COMPLETED), "cannot end a trial"),
        (S.COMPLETED, lambda m: m.abort(), "cannot abort: the session is completed"),
        (S.ABORTED, lambda m: m.pause(0.0), "cannot pause: the session is aborted"),
        (S.REVOKED, lambda m: m.end_as("aborted"), "cannot end as aborted: the session is revoked"),
        (S.PAUSED, lambda m: m.rerun(), "cannot stop a trial: the session is paused"),
    ],
)
def test_illegal_transitions_are_refused_and_change_nothing(state, event, message):
    m = SessionMachine([PATH, TARGET], state=state)
    before = m.checkpoint(), m.state
    with pytest.raises(IllegalTransition, match=message) as exc:
        event(m)
    assert isinstance(exc.value, SessionError)  # the API's 409
    assert (m.checkpoint(), m.state) == before


def test_a_start_end_is_chosen_for_a_path_only():
    m = SessionMachine([TARGET], state=S.INSTRUCTIONS)
    with pytest.raises(IllegalTransition, match="target-reaching trial starts at the centre"):
        m.begin()
    p = SessionMachine([PATH], state=S.CHOOSE_START)
    with pytest.raises(ValueError, match="end: must be 0"):
        p.check_end(2)
    with pytest.raises(ValueError, match="end: must be 0"):
        p.to_start(None, 0.0)
    assert p.state == S.CHOOSE_START


def test_a_failed_start_returns_to_the_instructions_unless_the_store_ended_it():
    m = SessionMachine([TARGET], state=S.INSTRUCTIONS)
    m.to_start(None, 0.0)
    m.start_failed()
    assert m.state == S.INSTRUCTIONS
    m.to_start(None, 0.0)
    m.end_as("aborted")  # another station aborted it while the start was being made
    m.start_failed()
    assert m.state == S.ABORTED and not m.follows("revoked")


@pytest.mark.parametrize(
    ("status", "checkpoint", "state"),
    [
        ("created", {}, S.WAITING),
        ("running", {"next_index": 1}, S.INSTRUCTIONS),  # resumed after a restart at its first unfinished item
        ("running", {"next_index": 2}, S.COMPLETED),  # every item done
        ("completed", {}, S.COMPLETED),
        ("aborted", {}, S.ABORTED),
        ("revoked", {}, S.REVOKED),
    ],
)
def test_a_stored_session_resumes_in_its_state(status, checkpoint, state):
    m = SessionMachine.resumed([PATH, TARGET], {**checkpoint, "completed": [5]}, status, rest_s=30.0)
    assert m.state == state and m.completed == [5] and m.rest_s == 30.0


def test_the_start_pose_tolerance():
    assert at_start((0.003, 0.004), (0.0, 0.0, 0.005))  # 5 mm away, 5 mm tolerance: there
    assert not at_start((0.003, 0.0041), (0.0, 0.0, 0.005))
    assert not at_start(None, (0.0, 0.0, 0.005))  # no sample since to_start began
