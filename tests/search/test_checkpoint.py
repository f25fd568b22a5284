import json

import pytest

from evoskill.search.checkpoint import CheckpointError, Checkpoints, decode, encode

BODY = {"generation": 3, "population": [[1, 0, 2]], "rng": {"state": 2**100 + 7}, "fitness": 0.1 + 0.2}


def test_a_checkpoint_round_trips_exactly(tmp_path):
    assert decode(encode(BODY).encode(), tmp_path / "c.json") == BODY


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda text: text[: len(text) // 2], "not valid JSON"),
        (lambda text: "\x00\xff garbage", "not valid JSON"),
        (lambda text: text.replace('"generation": 3', '"generation": 4'), "checksum"),
        (lambda text: text.replace('"version": 1', '"version": 99'), "version 99; this evoskill reads version 1"),
        (lambda text: json.dumps({"hello": 1}), "not an evoskill checkpoint"),
    ],
)
def test_damaged_checkpoints_are_named_with_what_is_wrong(tmp_path, damage, message):
    with pytest.raises(CheckpointError, match=message) as error:
        decode(damage(encode(BODY)).encode("utf-8", "surrogateescape"), tmp_path / "c.json")
    assert "c.json" in str(error.value)


def test_save_keeps_the_previous_checkpoint_and_load_falls_back_to_it(tmp_path):
    store = Checkpoints(tmp_path / "checkpoint.json", tmp_path / "checkpoint.prev.json")
    store.save({"generation": 1})
    assert not store.previous.exists()
    store.save({"generation": 2})
    assert Checkpoints(store.latest, store.previous).load() == ({"generation": 2}, None)
    assert decode(store.previous.read_bytes(), store.previous) == {"generation": 1}

    store.latest.write_text(store.latest.read_text()[:30])  # truncated, as by a crash
    reader = Checkpoints(store.latest, store.previous)
    body, note = reader.load()
    assert body == {"generation": 1}
    assert "checkpoint.json is not valid JSON" in note and "fell back to the previous checkpoint" in note

    reader.save({"generation": 2})  # the damaged file is never copied over the good one
    assert decode(store.previous.read_bytes(), store.previous) == {"generation": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.json", "checkpoint.prev.json"]


def test_no_usable_checkpoint_gives_both_reasons(tmp_path):
    (tmp_path / "checkpoint.json").write_text("{")
    with pytest.raises(CheckpointError, match="no usable checkpoint.*not valid JSON.*prev.json is missing"):
        Checkpoints(tmp_path / "checkpoint.json", tmp_path / "checkpoint.prev.json").load()
