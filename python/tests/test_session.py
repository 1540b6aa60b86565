"""Sessions as arrays: read_session, read_dataset, messages, against `engram inspect`."""

import json
import shutil
import warnings

import numpy as np
import pytest

import engram
from conftest import run


def test_a_session_read_equals_engram_inspects_counts(session_file, inspected):
    s = engram.read_session(session_file)
    assert s.status == inspected["status"] == "complete"
    assert s.damage is None and inspected["damage"] is None
    assert s.chunks == inspected["chunks"]
    assert s.task == inspected["task"] == "tmaze"
    assert s.counts == {c["topic"]: c["messages"] for c in inspected["channels"]}
    assert len(s.episodes) == len(inspected["episodes"]) == 12
    for e, i in zip(s.episodes, inspected["episodes"]):
        assert e.index == i["episode"]
        assert e.outcome == i["outcome"]
        assert e.reward == pytest.approx(i["reward"])
        assert e.cue == i["cue"]
        assert e.frames.n == i["frames"]
        assert e.steps.n == i["events"]


def test_the_arrays_have_the_documented_shapes_and_agree_with_each_other(session_file):
    s = engram.read_session(session_file)
    a = len(s.behaviors)
    assert s.behaviors == ["forward", "turn-left", "turn-right"]
    for e in s.episodes:
        n, k = e.frames.n, e.steps.n
        assert e.complete and k > 0
        f, ev, st = e.frames, e.events, e.steps
        assert f.sensors.shape == (n, 5) and f.sensors.dtype == np.float32
        assert f.odometry.shape == (n, 5) and f.odometry.dtype == np.float64
        assert not np.isnan(f.odometry).any(), "every frame's odometry was recorded"
        assert f.behavior.dtype == np.int32 and (f.behavior >= 0).all()
        assert f.stamp.dtype == np.uint64 and (np.diff(f.stamp.astype(np.int64)) > 0).all()
        assert (np.diff(f.seq.astype(np.int64)) == 1).all()
        assert ev.winner.shape == (n,) and ev.is_event.dtype == np.bool_
        assert ev.model_vector.shape == (n, 5)
        # The steps are cut at the frames whose entry is an event.
        assert np.array_equal(st.seq, f.seq[ev.is_event & (ev.winner >= 0)])
        assert np.array_equal(st.category, ev.winner[ev.is_event & (ev.winner >= 0)])
        assert np.array_equal(st.observation, ev.model_vector[ev.is_event & (ev.winner >= 0)])
        assert st.mask.shape == (k, a) and st.mask.dtype == np.bool_
        assert st.action.dtype == np.int64 and ((0 <= st.action) & (st.action < a)).all()
        assert st.terminal[-1] and not st.terminal[:-1].any()
        assert float(st.reward.sum()) == pytest.approx(e.reward)
        assert st.reward[-1] in (1.0, -0.5)
        # The lamp alternates: on (cue 1) in even episodes.
        assert e.cue == (1 if e.index % 2 == 0 else 0)


def test_every_message_of_every_topic_comes_as_plain_values(session_file):
    s = engram.read_session(session_file)
    counts = {}
    sensors = []
    for m in engram.messages(session_file):
        counts[m.topic] = counts.get(m.topic, 0) + 1
        assert isinstance(m.data, bytes) and m.log_time >= 0
        if m.topic == "/sensors":
            sensors.append(m.value["values"])
        if m.topic.startswith("/scene") or m.topic == "/tf":
            assert m.value is None  # not engram's: given as its CDR bytes
    assert {t: c for t, c in counts.items()} == {t: c for t, c in s.counts.items() if c}
    frames = np.concatenate([e.frames.sensors for e in s.episodes])
    assert np.array_equal(np.array(sensors, dtype=np.float32), frames)


def test_a_damaged_file_gives_every_whole_chunk_and_reports_it_as_inspect_does(
    engram_bin, session_file, tmp_path
):
    whole = engram.read_session(session_file)
    cut = tmp_path / "cut.mcap"
    data = open(session_file, "rb").read()
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.warns(engram.DamagedSessionWarning, match="cut.mcap"):
        s = engram.read_session(cut)
    inspected = json.loads(run(engram_bin, "inspect", str(cut), "--json", ok=(3,)).stdout)
    assert s.status == inspected["status"] == "damaged"
    assert s.damage == inspected["damage"] and s.damage_offset is not None
    assert s.chunks == inspected["chunks"] > 0
    assert s.counts == {c["topic"]: c["messages"] for c in inspected["channels"]}
    assert 0 < len(s.episodes) <= len(whole.episodes)
    for e, i in zip(s.episodes, inspected["episodes"]):
        assert (e.index, e.outcome, e.frames.n, e.steps.n) == (
            i["episode"],
            i["outcome"],
            i["frames"],
            i["events"],
        )
    # The episodes before the damage are whole, the same as in the whole file.
    for e in s.episodes[:-1]:
        w = whole.episodes[e.index]
        assert np.array_equal(e.frames.sensors, w.frames.sensors)
        assert np.array_equal(e.steps.action, w.steps.action)
    with pytest.warns(engram.DamagedSessionWarning):
        it = engram.messages(cut)
        n = sum(1 for _ in it)
    assert n == inspected["messages"] and it.status == "damaged"


def test_a_file_that_is_no_session_is_refused_naming_it(tmp_path):
    bad = tmp_path / "notes.txt"
    bad.write_text("not an mcap file\n")
    with pytest.raises(engram.EngramError, match="notes.txt is not an MCAP file"):
        engram.read_session(bad)
    with pytest.raises(engram.EngramError, match="missing.mcap"):
        engram.read_session(tmp_path / "missing.mcap")
    with pytest.raises(engram.EngramError, match="notes.txt"):
        engram.messages(bad)


def test_the_trainers_dataset_has_its_frozen_categories(session_file, tmp_path):
    d = engram.read_dataset([session_file])
    assert d.task == "tmaze" and d.sessions == ["S.mcap"] and d.skipped == [0]
    m, dim = d.models.shape
    assert dim == 5 and m >= 4
    assert len(d.episodes) == 12
    for e in d.episodes:
        st = e.steps
        assert st.n > 0 and st.terminal[-1]
        assert ((0 <= st.category) & (st.category < m)).all()
        # The observation is the frozen model vector of its category.
        assert np.array_equal(st.observation, d.models[st.category])
    copy = tmp_path / "copy.mcap"
    shutil.copy(session_file, copy)
    assert len(engram.read_dataset([session_file, copy]).episodes) == 24
    with pytest.raises(engram.EngramError, match="at least one session"):
        engram.read_dataset([])


def test_help_reads_like_the_readme():
    doc = engram.__doc__
    for words in ("read_session", "make_env", "pip install ./python", "DamagedSessionWarning"):
        assert words in doc
    assert engram.read_session.__doc__ and engram.Session.__doc__
