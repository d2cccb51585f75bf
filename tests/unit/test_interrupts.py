"""backend/interrupts.py: a signal inside a shielded() block (a store write) is raised at its end, never in
the middle; outside one at once."""

from __future__ import annotations

import os
import signal

import pytest

from backend.interrupts import interrupt_on_signals, shielded


@pytest.fixture()
def handlers():
    old = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    interrupt_on_signals()
    yield
    signal.signal(signal.SIGINT, old[0])
    signal.signal(signal.SIGTERM, old[1])


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_in_a_shielded_block_is_raised_when_the_block_ends(handlers, signum):
    done = []
    with pytest.raises(KeyboardInterrupt, match=f"signal {int(signum)}"):
        with shielded():
            with shielded():  # nested: only the outermost end raises
                os.kill(os.getpid(), signum)
                done.append("inner")
            done.append("outer")
    assert done == ["inner", "outer"]  # the whole write ran
    with shielded():  # the pending signal was consumed: a later block is not interrupted
        done.append("later")
    assert done[-1] == "later"


def test_outside_a_shielded_block_a_signal_interrupts_at_once(handlers):
    done = []
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGTERM)
        done.append("after")
    assert done == []
