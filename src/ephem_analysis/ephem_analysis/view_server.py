"""The viewer's web server: stdlib ``http.server`` on 127.0.0.1 only, JSON polling, no external assets.

Routes (all GET):

``/``                      the page (``static/index.html``)
``/static/<file>``         ``view.js``, ``view.css`` (the files of ``static/``, nothing else)
``/api/meta``              the trial: robots, kinds, arena, iterations, palette, mode
``/api/frames?from=N``     ``{"frames": [...], "next": M, "status": {...}}``: frames N..M-1
                           (at most :data:`MAX_FRAMES_PER_REQUEST`), see view_model.py
``/api/status``            live: ``state`` (waiting / running / stopped), ``clock_step``,
                           ``speed`` (it/s); replay: ``frames``

Requests whose ``Host`` is not this machine's loopback name are refused
(403), so a web page elsewhere cannot read the run through DNS rebinding.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

STATIC = Path(__file__).resolve().parent / "static"
STATIC_FILES = {"index.html": "text/html", "view.js": "text/javascript", "view.css": "text/css"}
MAX_FRAMES_PER_REQUEST = 2000
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


class FrameStore:
    """Frames (kept as JSON text), the trial's meta and a status callback, shared by threads."""

    def __init__(self, meta: dict[str, Any], status: Callable[[], dict[str, Any]] | None = None):
        self.meta = meta
        self._status = status or dict
        self._lock = threading.Lock()
        self._frames: list[str] = []

    def add(self, frame: dict[str, Any]) -> None:
        text = json.dumps(frame, separators=(",", ":"))
        with self._lock:
            self._frames.append(text)

    def extend(self, frames: list[dict[str, Any]]) -> None:
        for frame in frames:
            self.add(frame)

    def __len__(self) -> int:
        with self._lock:
            return len(self._frames)

    def status(self) -> dict[str, Any]:
        return {"mode": self.meta.get("mode"), "frames": len(self), **self._status()}

    def frames_json(self, start: int) -> bytes:
        with self._lock:
            start = max(0, min(start, len(self._frames)))
            chunk = self._frames[start:start + MAX_FRAMES_PER_REQUEST]
            nxt = start + len(chunk)
        status = json.dumps(self.status(), separators=(",", ":"))
        return f'{{"frames":[{",".join(chunk)}],"next":{nxt},"status":{status}}}'.encode()


class _Handler(BaseHTTPRequestHandler):
    server: ViewServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002  quiet unless asked
        if self.server.verbose:
            super().log_message(format, *args)

    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type + ("; charset=utf-8" if content_type.startswith("text") or
                                                         content_type.endswith("json") else ""))
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, data: Any) -> None:
        self._send(200, json.dumps(data, separators=(",", ":")).encode(), "application/json")

    def _host_ok(self) -> bool:
        host = (self.headers.get("Host") or "").strip().lower()
        name = host.rsplit(":", 1)[0] if not host.startswith("[") else host.split("]")[0] + "]"
        return name in LOOPBACK_NAMES

    def do_GET(self) -> None:  # noqa: N802  (http.server's name)
        if not self._host_ok():
            self._send(HTTPStatus.FORBIDDEN, b"forbidden: the viewer answers on 127.0.0.1 only\n", "text/plain")
            return
        url = urlsplit(self.path)
        path = url.path
        store = self.server.store
        try:
            if path in ("/", "/index.html"):
                self._send(200, (STATIC / "index.html").read_bytes(), "text/html")
            elif path.startswith("/static/") and path[len("/static/"):] in STATIC_FILES:
                name = path[len("/static/"):]
                self._send(200, (STATIC / name).read_bytes(), STATIC_FILES[name])
            elif path == "/api/meta":
                self._json(store.meta)
            elif path == "/api/status":
                self._json(store.status())
            elif path == "/api/frames":
                query = parse_qs(url.query)
                try:
                    start = int(query.get("from", ["0"])[0])
                except ValueError:
                    self._send(HTTPStatus.BAD_REQUEST, b"from: not an integer\n", "text/plain")
                    return
                self._send(200, store.frames_json(start), "application/json")
            elif path == "/favicon.ico":
                self._send(HTTPStatus.NO_CONTENT, b"", "text/plain")
            else:
                self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
        except (BrokenPipeError, ConnectionResetError):
            pass


class ViewServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, store: FrameStore, port: int = 0, verbose: bool = False):
        self.store = store
        self.verbose = verbose
        super().__init__(("127.0.0.1", port), _Handler)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/"

    def start(self) -> threading.Thread:
        """Serve in a daemon thread."""
        thread = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.2}, name="view-http",
                                  daemon=True)
        thread.start()
        return thread
