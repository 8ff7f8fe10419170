"""Request bodies of the heavy routes, read and validated inside a plan slot, off the event loop.

FastAPI would parse a body with ``json.loads`` on the event loop before the route runs, so a 16 MB body would
block every other request and cost Python objects for every token before any limit applies. The heavy routes
(``/workspaces``, ``/plan``, ``/cost``, ``/check``) instead take a slot from the pool first (503 when none is
free), then read the raw bytes and validate them with pydantic's JSON parser (``model_validate_json``: no
intermediate Python objects, a bounded nesting depth) in a pool thread. Errors keep the shape of every other 422.
"""

from __future__ import annotations

from typing import TypeVar

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

from service.app.content_type import require_json_content_type
from service.app.pool import PlanSlot

ModelT = TypeVar("ModelT", bound=BaseModel)


def validate_json_body(model: type[ModelT], raw: bytes) -> ModelT:
    """``raw`` (UTF-8 JSON) validated as ``model``; RequestValidationError (→ 422) naming what was expected."""
    if not raw.strip():
        raise RequestValidationError([{"loc": ("body",), "msg": f"request body is empty; expected a JSON object "
                                       f"({model.__name__})", "type": "missing"}])
    try:
        return model.model_validate_json(raw)
    except ValidationError as error:
        errors = [{"loc": ("body", *e["loc"]), "msg": e["msg"], "type": e["type"]} for e in error.errors()]
        raise RequestValidationError(errors) from None


async def read_raw_json_body(request: Request) -> bytes:
    """The request's body bytes, its content type checked (415); parse them in a pool thread
    (``validate_json_body``), e.g. in the same job as the work they ask for, which saves a thread hop."""
    require_json_content_type(request)
    return await request.body()


async def read_json_body(request: Request, model: type[ModelT], slot: PlanSlot) -> ModelT:
    """The request's body as ``model``: content type checked (415), bytes read, then parsed in ``slot``'s thread."""
    raw = await read_raw_json_body(request)
    return await slot.run(lambda: validate_json_body(model, raw))
