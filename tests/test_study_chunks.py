"""A study's kept chunks (docs/studies.md): exact records, the resume check, the digests. No solving here."""

import json

import numpy as np
import pytest

from shiproute_jax.errors import ShiprouteError
from shiproute_jax.io.study_chunks import ChunkStore, arrays_digest, chunk_folder, file_digest
from shiproute_jax.study_results import ChunkOutcome, StudyEntry

FINGERPRINT = {"scenario file": "s.toml sha256 0123", "--alpha": [0.5, 0.7], "--seed": 1}
LAYOUT = {"chunk size": 1, "chunks": 2}


def _entry(rng, alpha: float, feasible=True) -> StudyEntry:
    route = np.cumsum(rng.normal(size=(7, 2)), axis=0)
    return StudyEntry(
        alpha=alpha,
        departure_offset_hours=np.float64(6.0) / 7.0,
        route=route,
        eta_hours=np.cumsum(rng.random(7)),
        cost={"S": np.float64(rng.random()), "T": 1 / 3, "C": 2 / 3, "length_nm": 100.0 + 1e-13},
        feasible=feasible,
        family="corridor 2",
        member=np.int64(3),
        member_S=[np.float32(0.1), 1 / 7],
        converged_round=np.int64(5),
        proposals=np.int64(12345),
        arrival_hours=None,
        speeds=rng.random(6) * 10,
        reasons=[] if feasible else ["leg 3 meets obstacle 1"],
    )


def test_an_entry_and_a_chunk_come_back_from_json_unchanged():
    rng = np.random.default_rng(3)
    outcome = ChunkOutcome([_entry(rng, 0.5), _entry(rng, 0.7, feasible=False)], 42)
    back = ChunkOutcome.from_record(json.loads(json.dumps(outcome.record())))
    assert back.evaluations == 42 and back.diagnostics is None
    for a, b in zip(outcome.entries, back.entries):
        for name in ("route", "eta_hours", "speeds"):
            assert getattr(b, name).dtype == np.float64
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name))  # bit for bit, not close
        np.testing.assert_array_equal(list(b.cost.values()), list(a.cost.values()))
        assert b.member_S == [float(v) for v in a.member_S]
        assert b.to_json() == a.to_json()
        assert (b.alpha, b.member, b.converged_round, b.proposals, b.reasons) == (
            a.alpha,
            a.member,
            a.converged_round,
            a.proposals,
            [str(r) for r in a.reasons],
        )


def test_a_chunk_is_kept_whole_and_resumed_only_by_the_same_study(tmp_path):
    folder = chunk_folder(tmp_path / "study.nc")
    assert folder.name == "study.nc.chunks"
    first = ChunkStore(folder, FINGERPRINT)
    assert first.finished(LAYOUT) == {}
    first.write(1, {"evaluations": 3, "entries": []})
    assert [p.name for p in folder.iterdir()] == ["chunk-00001.json"]  # no temporary left beside it
    again = ChunkStore(folder, FINGERPRINT, resume=True)
    again.check_kept()
    assert again.finished(LAYOUT) == {1: {"evaluations": 3, "entries": []}} and again.reused == 1
    for name, value in (("--seed", 2), ("scenario file", "s.toml sha256 4567")):
        changed = ChunkStore(folder, {**FINGERPRINT, name: value}, resume=True)
        with pytest.raises(ShiprouteError, match=f"holds chunks of another study: {name} differs"):
            changed.check_kept()
    other_layout = ChunkStore(folder, FINGERPRINT, resume=True)
    other_layout.check_kept()  # the settings match; the layout is checked once it is known
    with pytest.raises(ShiprouteError, match="chunk size differs"):
        other_layout.finished({**LAYOUT, "chunk size": 2})


def test_an_unreadable_chunk_is_solved_again_and_a_fresh_start_clears_the_folder(tmp_path):
    folder = tmp_path / "s.nc.chunks"
    store = ChunkStore(folder, FINGERPRINT)
    store.finished(LAYOUT)
    store.write(0, {"evaluations": 1, "entries": []})
    (folder / "chunk-00001.json").write_text('{"chunk": 1, "outcome": {"entr')
    resumed = ChunkStore(folder, FINGERPRINT, resume=True)
    assert list(resumed.finished(LAYOUT)) == [0] and resumed.unreadable == ["chunk-00001.json"]
    assert ChunkStore(folder, FINGERPRINT).finished(LAYOUT) == {} and not list(folder.iterdir())
    store.remove()
    assert not folder.exists()


def test_the_digests_follow_the_content(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text("alpha = 0.5\n")
    before = file_digest(path)
    assert file_digest(path) == before
    path.write_text("alpha = 0.6\n")
    assert file_digest(path) != before
    values = np.arange(12.0).reshape(3, 4)
    assert arrays_digest([values, None]) == arrays_digest([values.copy(), None])
    assert arrays_digest([values]) != arrays_digest([values.reshape(4, 3)])  # the shape counts
    assert arrays_digest([values]) != arrays_digest([values.astype(np.float32)])  # and the dtype
    nudged = values.copy()
    nudged[1, 2] += 1e-12
    assert arrays_digest([values]) != arrays_digest([nudged])
