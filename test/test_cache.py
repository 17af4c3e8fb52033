"""The design cache's one helper: a key that changes with every input, and a stored
result that is made again when its file is damaged, foreign or refused, never trusted."""

from __future__ import annotations

import json

import pytest

from uvg_ros.model.cache import CacheFile, CacheTable, cache_file, cache_key

INPUTS = ("foot_fits", 2, [3, 2], {"mass": 1.5, "length": 0.4}, b"\x00\x01", 0.1)


@pytest.mark.parametrize("i, other", [
    (0, "foot_fit"), (1, 3), (2, [2, 3]), (3, {"mass": 1.5, "length": 0.41}),
    (4, b"\x00\x02"), (5, 0.1 + 2 ** -55),  # the last bit of a float counts
], ids=["kind", "int", "list", "mapping", "bytes", "float"])
def test_the_key_changes_when_any_input_changes(i, other):
    changed = list(INPUTS)
    changed[i] = other
    assert cache_key(*changed) != cache_key(*INPUTS)


def test_the_key_is_the_same_for_the_same_inputs_and_frames_each_input():
    assert cache_key(*INPUTS) == cache_key(*INPUTS)
    same_mapping = {"length": 0.4, "mass": 1.5}  # key order is not an input
    assert cache_key(*INPUTS[:3], same_mapping, *INPUTS[4:]) == cache_key(*INPUTS)
    assert cache_key("ab", "c") != cache_key("a", "bc")
    assert cache_key("as", "b") != cache_key("a", "sb")  # not even with the type tags
    assert cache_key("1") != cache_key(1) != cache_key(b"1")
    assert len(cache_key("x")) == 24 and len(cache_key("x", length=16)) == 16


def test_cache_file_paths_are_kind_and_key_under_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    entry = cache_file("foot_fits", 2, "x")
    assert entry.path == tmp_path / "foot_fits" / f"{entry.key}.json"
    assert entry.key == cache_key("foot_fits", 2, "x")


def _positive(value):
    """A parse that accepts a positive number only (raises for a non-number)."""
    return value if float(value) > 0 else None


@pytest.fixture
def made(tmp_path):
    calls = []

    def make():
        calls.append(1)
        return 2.5

    entry = CacheFile(tmp_path / "kind" / "k.json", "k")
    return entry, calls, lambda: entry.get_or_make(make, _positive, lambda v: v)


def test_a_result_is_made_once_then_read_back(made):
    entry, calls, get = made
    assert get() == 2.5 and get() == 2.5
    assert calls == [1]
    assert json.loads(entry.path.read_text()) == {"key": "k", "value": 2.5}


@pytest.mark.parametrize("text", [
    '{"key": "k", "val',                    # cut short (a killed writer)
    "[1, 2]",                               # not a record
    json.dumps({"key": "other", "value": 2.5}),  # another key's file
    json.dumps({"key": "k"}),               # no value
    json.dumps({"key": "k", "value": -1.0}),     # parse refuses it
    json.dumps({"key": "k", "value": "wide"}),   # parse raises on it
], ids=["truncated", "not-a-record", "other-key", "no-value", "refused", "malformed"])
def test_a_damaged_or_foreign_file_is_made_again_and_mended(made, text):
    entry, calls, get = made
    get()
    entry.path.write_text(text)
    assert get() == 2.5
    assert calls == [1, 1]
    assert entry.load(_positive) == 2.5  # the file holds the new result


def test_a_cache_that_cannot_be_written_is_skipped(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    entry = CacheFile(blocker / "kind" / "k.json", "k")  # its directory cannot exist
    assert entry.get_or_make(lambda: 1.0, _positive, lambda v: v) == 1.0
    assert entry.load(_positive) is None


def test_a_table_keeps_entries_and_refuses_damaged_ones(tmp_path):
    table = CacheTable(tmp_path / "table.json")
    assert table.get("a", _positive) is None
    table.put("a", 1.0)
    table.put("b", -2.0)
    assert table.get("a", _positive) == 1.0
    assert table.get("b", _positive) is None  # refused by parse
    assert json.loads(table.path.read_text()) == {"a": 1.0, "b": -2.0}
    table.path.write_text('{"a": 1.')  # cut short: an empty table, rewritten on put
    assert table.get("a", _positive) is None
    table.put("c", 3.0)
    assert json.loads(table.path.read_text()) == {"c": 3.0}
