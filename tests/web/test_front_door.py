"""The server's front door and the API docs: `/` leads to the pages, and /docs and /redoc load
everything from this server (an air-gapped hospital network has no CDN)."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from tests.web import seed


def test_root_redirects_to_the_pages_and_docs_need_no_cdn(tmp_path):
    app = seed.make_app(tmp_path)
    seed.ensure_schema(app)
    client = TestClient(app, follow_redirects=False)
    root = client.get("/")
    assert root.status_code == 307 and root.headers["location"] == "/web/"
    assert client.get("/web/").headers["location"].startswith("/web/subjects")
    for page in ("/docs", "/redoc"):
        html = client.get(page).text
        urls = re.findall(r'(?:src|href)="([^"]+)"', html)
        assert urls and all(u.startswith("/") for u in urls), urls
        assert "openapi.json" in html and "https://" not in html, page
        for url in urls:
            asset = client.get(url)
            assert asset.status_code == 200 and len(asset.content) > 1000, url
    assert client.get("/docs/assets/../../etc/passwd").status_code == 404
    assert client.get("/docs/assets/secret.py").status_code == 404
    assert "/subjects" in client.get("/openapi.json").json()["paths"]
