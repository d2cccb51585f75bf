"""Recorder: channel list of the contract, chunks concatenate to the full array, flush semantics."""

import numpy as np
import pytest

from device.recorder import CHANNEL_NAMES, CHANNELS, COL, N_CHANNELS, Recorder

CONTRACT = (
    "t_sim t_cpu q0 q1 q2 x y z vx vy vz hx hy hz fx fy fz fbx fby fbz tau_cmd0 tau_cmd1 tau_cmd2 "
    "tau0 tau1 tau2 saturated penetration element xeq_x xeq_y intent phase"
).split()


def test_channels_are_the_contract():
    assert list(CHANNEL_NAMES) == CONTRACT
    assert dict(CHANNELS)["tau0"] == "N·m" and dict(CHANNELS)["penetration"] == "m"
    assert COL["phase"] == N_CHANNELS - 1


@pytest.mark.parametrize("chunk", [1, 7, 250])
def test_chunks_concatenate_to_the_same_array(chunk):
    rng = np.random.default_rng(chunk)
    rows = rng.normal(size=(1003, N_CHANNELS))
    got = []
    rec = Recorder(sink=got.append, chunk_samples=chunk)
    for r in rows:
        rec.append(tuple(r))
    assert all(c.shape == (chunk, N_CHANNELS) for c in got)
    assert len(got) == 1003 // chunk
    assert np.array_equal(rec.to_array(), rows)  # includes the unflushed tail
    rec.flush()
    assert np.array_equal(np.concatenate(got), rows)
    assert np.array_equal(rec.last(), rows[-1])
    rec.flush()  # nothing pending: no empty chunk
    assert sum(len(c) for c in got) == 1003


def test_sink_chunks_are_copies():
    got = []
    rec = Recorder(sink=got.append, chunk_samples=2)
    for i in range(4):
        rec.append((float(i),) * N_CHANNELS)
    assert got[0][0, 0] == 0.0 and got[1][0, 0] == 2.0


def test_bad_row_and_chunk_size():
    with pytest.raises(ValueError, match="chunk_samples"):
        Recorder(chunk_samples=0)
    rec = Recorder()
    with pytest.raises(ValueError):
        rec.append((1.0, 2.0))
    assert rec.to_array().shape == (0, N_CHANNELS)


def test_keep_false_bounds_memory_but_feeds_the_sink():
    got = []
    rec = Recorder(sink=got.append, chunk_samples=10, keep=False)
    rows = np.arange(25 * N_CHANNELS, dtype=float).reshape(25, N_CHANNELS)
    for r in rows:
        rec.append(tuple(r))
    assert rec._chunks == [] and np.array_equal(rec.to_array(), rows[20:])
    assert np.array_equal(rec.last(), rows[-1])
    rec.flush()
    assert np.array_equal(np.concatenate(got), rows) and rec.n_samples == 25


def test_a_recorder_of_another_width_chunks_the_same_way_and_refuses_a_bad_width():
    """width= records rows of that many values (the assist's channels use 5), chunked like the samples;
    held() counts kept rows plus the tail; width < 1 is refused naming the field."""
    got = []
    rec = Recorder(sink=got.append, chunk_samples=4, width=3)
    rows = [(float(i), -float(i), 2.0 * i) for i in range(10)]
    for r in rows:
        rec.append(r)
    assert [len(c) for c in got] == [4, 4] and all(c.shape[1] == 3 for c in got)
    assert rec.held() == 10 and np.array_equal(rec.to_array(), np.array(rows))
    assert Recorder(width=2).to_array().shape == (0, 2)
    with pytest.raises(ValueError, match="width"):
        Recorder(width=0)
