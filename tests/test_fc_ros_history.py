"""fc_ros.history: the last messages of one type, kept serialized, round-trip
through their saved form (base64 CDR), keep only the last ``maxlen``, and
refuse saved items that do not decode. No DDS participant."""

from __future__ import annotations

import json

import pytest

from fc_ros.history import History
from fc_ros.time import to_msg
from msgs_schema.msg import EscState, Throughput


def _window(k: int) -> Throughput:
    return Throughput(window_start=to_msg(60.0 * k), window_end=to_msg(60.0 * (k + 1)), completed=k,
                      rate_per_hour=60.0 * k, run_id="r1")


def test_a_history_round_trips_through_its_encoded_form_oldest_first():
    sent = History(Throughput, 5)
    for k in range(3):
        sent.append(_window(k))
    saved = json.loads(json.dumps(sent.encoded()))  # as a JSON state file keeps it
    again = History.load(Throughput, saved, 5)
    assert list(again) == list(sent) == [_window(k) for k in range(3)]
    assert again.encoded() == saved


def test_a_history_keeps_the_last_maxlen_messages_as_they_were_appended():
    sent = History(Throughput, 2)
    msg = _window(0)
    sent.append(msg)
    msg.completed = 99  # changed after the append: the history kept it as it was
    for k in (1, 2):
        sent.append(_window(k))
    assert list(sent) == [_window(1), _window(2)]
    assert list(History.load(Throughput, sent.encoded(), 1)) == [_window(2)], "loaded: its last maxlen"


def test_an_empty_history_encodes_to_an_empty_list():
    assert History(EscState, 3).encoded() == []
    assert list(History.load(EscState, [], 3)) == []


@pytest.mark.parametrize("item", ["not base64!", "AAEAAP8=", 3], ids=["not base64", "not a message", "not a string"])
def test_a_saved_item_that_does_not_decode_is_refused(item):
    good = History(Throughput, 3)
    good.append(_window(0))
    with pytest.raises(ValueError, match="saved message 1 does not decode as Throughput"):
        History.load(Throughput, [*good.encoded(), item], 3)
