"""
serve.py
--------

Serve one viewer page on the loopback interface (``usdautorig view --serve``).

Only ``GET /`` (and ``/index.html``) answers, with the page from memory; every
other path is a 404. The server binds 127.0.0.1, never another interface.
"""

from __future__ import annotations

import logging
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

__all__ = ["page_server"]

log = logging.getLogger(__name__)


def page_server(page: str, port: int = 0) -> ThreadingHTTPServer:
    """A server of ``page`` on 127.0.0.1 (``port`` 0: a free one); call ``serve_forever()`` on it.

    The bound port is ``server.server_address[1]``.
    """
    body = page.encode("utf-8")

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (the http.server interface)
            if self.path.split("?", 1)[0] not in ("/", "/index.html"):
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format, *args):  # noqa: A002 (the http.server interface)
            log.debug("view server: " + format, *args)

    return ThreadingHTTPServer(("127.0.0.1", int(port)), Handler)
