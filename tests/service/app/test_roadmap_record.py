"""A roadmap edge pass as a shared-store record: exact round trip; bytes for another workspace or roadmap, of another
format or length, or altered are refused with the reason."""

import hashlib
import json

import numpy as np
import pytest

from service.app.roadmap_record import MAGIC, RoadmapRecord, decode_roadmap_record, encode_roadmap_record
from service.app.workspace_record import CorruptRecordError

WORKSPACE, ROADMAP = "a" * 24, "b" * 24


def _record(edges: int = 1000) -> RoadmapRecord:
    rng = np.random.default_rng(4)
    return RoadmapRecord(WORKSPACE, ROADMAP, rng.integers(0, 6, edges).astype(np.int8),
                         rng.integers(0, 300, edges).astype(np.int32))


def test_a_roadmap_record_round_trips_exactly() -> None:
    record = _record()
    back = decode_roadmap_record(encode_roadmap_record(record), WORKSPACE, ROADMAP)
    assert (back.workspace_id, back.roadmap) == (WORKSPACE, ROADMAP)
    np.testing.assert_array_equal(back.edge_status, record.edge_status)
    np.testing.assert_array_equal(back.edge_evaluated, record.edge_evaluated)
    assert back.edge_status.dtype == np.int8 and back.edge_evaluated.dtype == np.int32
    empty = decode_roadmap_record(encode_roadmap_record(_record(0)), WORKSPACE, ROADMAP)
    assert empty.edge_status.shape == (0,)


def _resealed(data: bytes, **changes) -> bytes:
    body = data[len(MAGIC) + 32:]
    length = int.from_bytes(body[:4], "big")
    text = json.dumps(json.loads(body[4:4 + length]) | changes).encode()
    body = len(text).to_bytes(4, "big") + text + body[4 + length:]
    return MAGIC + hashlib.sha256(body).digest() + body


def test_bad_roadmap_records_are_refused_with_the_reason() -> None:
    data = encode_roadmap_record(_record())
    flipped = bytearray(data)
    flipped[-1] ^= 0x01
    cases = {
        b"": "no record header",
        b"C2GWSR1\n" + data[len(MAGIC):]: "no record header",  # a workspace record under the roadmap key
        data[:-10]: "checksum mismatch",
        bytes(flipped): "checksum mismatch",
        _resealed(data, format=2): "roadmap record format 2",
        _resealed(data, workspace="c" * 24): "stored under",
        _resealed(data, roadmap="d" * 24): "this replica's is",
        _resealed(data, edges=999): "do not match its 999 edges",
        _resealed(data, edges="1000"): "do not match",
        _resealed(data)[:-5]: "checksum mismatch",
    }
    for bad, reason in cases.items():
        with pytest.raises(CorruptRecordError, match=reason):
            decode_roadmap_record(bad, WORKSPACE, ROADMAP)


def test_statuses_and_counts_of_different_lengths_are_not_encoded() -> None:
    with pytest.raises(ValueError, match="one \\(E,\\) each"):
        encode_roadmap_record(RoadmapRecord(WORKSPACE, ROADMAP, np.zeros(3, np.int8), np.zeros(4, np.int32)))
