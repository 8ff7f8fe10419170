"""``GET /viewer``: the browser viewer (scene, robot, cost-to-go map, planned motion); its files are under
``/viewer/static`` (mounted by ``create_app``). Open without the API key: the page holds no data and asks for the
key itself."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse, RedirectResponse

from service.app.viewer import INDEX_HTML

router = APIRouter(tags=["viewer"])


@router.get("/viewer", summary="The browser viewer", response_class=FileResponse)
def get_viewer() -> FileResponse:
    """An HTML page that plans through this service and draws the result (three.js, shipped with the package)."""
    return FileResponse(INDEX_HTML, media_type="text/html")


@router.get("/", include_in_schema=False)
def root() -> RedirectResponse:
    return RedirectResponse("/viewer")
