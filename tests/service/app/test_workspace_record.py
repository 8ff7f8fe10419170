"""Workspace records for the shared store: exact round trip, and every kind of bad bytes refused, never decoded."""

from __future__ import annotations

import hashlib
import json
import time

import numpy as np
import pytest

from service.app.cache import workspace_id
from service.app.workspace_record import (
    MAGIC,
    CorruptRecordError,
    WorkspaceRecord,
    decode_record,
    encode_record,
)
from service.collision.distance_grid import GridSamples
from service.model.runtime import GeneratedWeights
from service.workspace import Box, Circle, Cylinder, Sphere, Workspace
from service.workspace.primitives import PRIMITIVE_CLASSES


def _record(weights: bool = True) -> WorkspaceRecord:
    workspace = Workspace.from_primitives([Box((0.5, 0.0, 0.2), (0.1, 0.2, 0.3), 0.3), Sphere((0.0, 0.4, 0.3), 0.1)],
                                          n_points=256)
    rng = np.random.default_rng(0)
    generated = GeneratedWeights(rng.normal(size=(8, 14)), rng.uniform(0.5, 2.0, size=(8, 14))) if weights else None
    grid = GridSamples((-1.0, -1.0, -0.1), (20, 20, 12), 0.1, 0.2, np.array([3, 17, 4000]),
                       np.array([-0.2, 0.05, 0.125]))
    return WorkspaceRecord(workspace_id("gen3", workspace.fingerprint), "gen3", workspace,
                           "0123456789abcdef" if weights else None, generated, 12.5, grid if weights else None)


@pytest.mark.parametrize("weights", [True, False])
def test_a_record_round_trips_exactly(weights: bool) -> None:
    record = _record(weights)
    before = time.time()
    decoded = decode_record(encode_record(record), record.id)
    assert before - 1 <= decoded.stored_unix_s <= time.time() + 1  # when it was encoded for storing
    assert (decoded.id, decoded.robot, decoded.model_version, decoded.encode_ms) == (
        record.id, "gen3", record.model_version, 12.5)
    assert decoded.workspace.fingerprint == record.workspace.fingerprint
    assert [p.to_dict() for p in decoded.workspace.primitives] == [p.to_dict() for p in record.workspace.primitives]
    np.testing.assert_array_equal(decoded.workspace.points_m, record.workspace.points_m)
    if weights:
        np.testing.assert_array_equal(decoded.weights.centres, record.weights.centres)
        np.testing.assert_array_equal(decoded.weights.inverse_widths, record.weights.inverse_widths)
        grid = decoded.grid
        assert (grid.origin_m, grid.shape, grid.resolution_m, grid.band_m) == ((-1.0, -1.0, -0.1), (20, 20, 12),
                                                                              0.1, 0.2)
        np.testing.assert_array_equal(grid.index, record.grid.index)
        np.testing.assert_array_equal(grid.values, record.grid.values)
    else:
        assert decoded.weights is None and decoded.grid is None


def _resealed(body: bytes) -> bytes:
    """A record whose checksum matches ``body``: what a writer of another format (or a bug) could leave."""
    return MAGIC + hashlib.sha256(body).digest() + body


def _body_with_header(data: bytes, **changes) -> bytes:
    body = data[len(MAGIC) + 32:]
    length = int.from_bytes(body[:4], "big")
    header = json.loads(body[4:4 + length]) | changes
    text = json.dumps(header).encode()
    return len(text).to_bytes(4, "big") + text + body[4 + length:]


def test_bad_bytes_are_refused_with_the_reason() -> None:
    record = _record()
    data = encode_record(record)
    flipped = bytearray(data)
    flipped[-3] ^= 0x01
    cases = {
        b"\x80\x04\x95pickle": "no record header",  # a pickle (never unpickled)
        b"": "no record header",
        data[:-8]: "checksum mismatch",
        bytes(flipped): "checksum mismatch",
        _resealed(_body_with_header(data, format=2)): "record format 2",
        _resealed(_body_with_header(data, id="f" * 24)): "stored under",
        _resealed(_body_with_header(data, robot="arm3")): "do not hash to its id",
        _resealed(_body_with_header(data, arrays=[{"name": "points_m", "dtype": "|O", "shape": [256, 3]}])):
            "unexpected array",
        _resealed(_body_with_header(data)[:-16]): "run",
        _resealed(_body_with_header(data, grid=None)): "do not match its header",
        _resealed(b"\xff\xff\xff\xff{}"): "header length",
        _resealed(b"\x00\x00\x00\x02[]"): "header is not an object",
        _resealed(_body_with_header(data, stored_unix_s="yesterday")): "is not a time",
    }
    for bad, reason in cases.items():
        with pytest.raises(CorruptRecordError, match=reason):
            decode_record(bad, record.id)
    with pytest.raises(CorruptRecordError, match="stored under"):
        decode_record(data, "0" * 24)


def test_every_primitive_round_trips_through_a_record() -> None:
    workspaces = [Workspace.from_primitives([Box((0.5, 0.0, 0.2), (0.1, 0.2, 0.3), 0.3), Sphere((0.0, 0.4, 0.3), 0.1),
                                             Cylinder((-0.3, -0.2, 0.25), 0.07, 0.5)], n_points=256),
                  Workspace.from_primitives([Circle((0.5, -0.4), 0.1)], n_points=64)]
    assert {type(p) for w in workspaces for p in w.primitives} == set(PRIMITIVE_CLASSES)
    for workspace in workspaces:
        robot = "gen3" if workspace.dim == 3 else "planar2"
        record = WorkspaceRecord(workspace_id(robot, workspace.fingerprint), robot, workspace, None, None)
        decoded = decode_record(encode_record(record), record.id)
        assert decoded.workspace.primitives == workspace.primitives
        assert decoded.workspace.fingerprint == workspace.fingerprint
        np.testing.assert_array_equal(decoded.workspace.points_m, workspace.points_m)
