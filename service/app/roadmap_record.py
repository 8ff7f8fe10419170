"""A workspace's roadmap edge pass as bytes for the shared store, so that a replica that fetches the workspace skips
the costliest part of its roadmap invalidation (the edge pass: 0.2–0.45 s of CPU per gen3 workspace here).

Layout as ``workspace_record`` (``MAGIC``, sha256 of the body, header JSON, arrays): the header names the workspace
and the roadmap (``service.planner.roadmap_repair.roadmap_fingerprint``: the roadmap, the robot's URDF and the
invalidation's options), the arrays are the edge statuses (E,) int8 and the configurations evaluated per edge (E,)
int32. A replica refuses a record for another workspace or roadmap, and checks the statuses against its own vertex
pass (``service.roadmap.validity.known_edge_pass``). Every path the roadmap gives is validated with FCL before a plan
keeps it, so even a wrong status could never make a returned path collide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.app.workspace_record import CorruptRecordError, sealed, unsealed

MAGIC = b"C2GRME1\n"
FORMAT = 1


@dataclass(frozen=True)
class RoadmapRecord:
    """The edge pass of roadmap ``roadmap`` (a fingerprint) in workspace ``workspace_id``: ``edge_status`` (E,) int8
    (``service.roadmap.kernels`` statuses), ``edge_evaluated`` (E,) int32."""

    workspace_id: str
    roadmap: str
    edge_status: np.ndarray
    edge_evaluated: np.ndarray


def encode_roadmap_record(record: RoadmapRecord) -> bytes:
    """The record's bytes (see the module docstring)."""
    status = np.ascontiguousarray(record.edge_status, dtype=np.int8)
    evaluated = np.ascontiguousarray(record.edge_evaluated, dtype="<i4")
    if status.shape != evaluated.shape or status.ndim != 1:
        raise ValueError(f"edge statuses {status.shape} and counts {evaluated.shape} must be one (E,) each")
    header = {"format": FORMAT, "workspace": record.workspace_id, "roadmap": record.roadmap, "edges": len(status)}
    return sealed(MAGIC, header, [status, evaluated])


def decode_roadmap_record(data: bytes, workspace_id: str, roadmap: str) -> RoadmapRecord:
    """The record in ``data`` for ``workspace_id`` and the roadmap fingerprinted ``roadmap``; CorruptRecordError
    says what is wrong (another format, workspace or roadmap; a wrong length)."""

    def decode(body: memoryview, header: dict, offset: int) -> RoadmapRecord:
        if header.get("format") != FORMAT:
            raise CorruptRecordError(f"roadmap record format {header.get('format')!r}; expected {FORMAT}")
        if header.get("workspace") != workspace_id:
            raise CorruptRecordError(f"roadmap record is for workspace {header.get('workspace')!r}, stored under "
                                     f"{workspace_id!r}")
        if header.get("roadmap") != roadmap:
            raise CorruptRecordError(f"roadmap record is for roadmap {header.get('roadmap')!r}; this replica's is "
                                     f"{roadmap!r}")
        edges = header.get("edges")
        if not isinstance(edges, int) or edges < 0 or offset + 5 * edges != len(body):
            raise CorruptRecordError(f"roadmap record arrays do not match its {edges!r} edges")
        status = np.frombuffer(body, dtype=np.int8, count=edges, offset=offset)
        evaluated = np.frombuffer(body, dtype="<i4", count=edges, offset=offset + edges)
        return RoadmapRecord(workspace_id, roadmap, status, evaluated)

    return unsealed(data, MAGIC, "roadmap record", decode)
