"""The browser viewer's static files (``GET /viewer``): HTML, JavaScript and vendored three.js; no CDN."""

from pathlib import Path

STATIC_DIR = Path(__file__).parent / "static"
INDEX_HTML = STATIC_DIR / "index.html"
