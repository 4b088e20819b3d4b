"""`service.cli.client.Client` against a small HTTP server: it keeps one connection alive, opens
another when the service closed an idle one (and sends the request once more), sends a request
refused with `503` and `Retry-After` again after that long (for a while), and turns an error
status into `JobError` with the service's detail."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from service.cli.client import Client, JobError


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"  # keep-alive unless the answer closes

    def log_message(self, *args) -> None:  # quiet
        pass

    def do_GET(self) -> None:
        server = self.server
        server.requests.append((self.path, self.client_address))  # type: ignore[attr-defined]
        headers = {}
        if self.path == "/missing":
            body, status = json.dumps({"detail": "no such job"}).encode(), 404
        elif self.path.startswith("/busy") and server.refusals > 0:  # type: ignore[attr-defined]
            server.refusals -= 1  # type: ignore[attr-defined]
            body, status, headers = json.dumps({"detail": "past the wait bound"}).encode(), 503, {"Retry-After": "1"}
        else:
            body, status = json.dumps({"path": self.path}).encode(), 200
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        for name, value in headers.items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(body)
        if server.drop_after_answer:  # type: ignore[attr-defined]
            self.close_connection = True  # an idle timeout, without telling the client


@pytest.fixture
def server():
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    httpd.requests, httpd.drop_after_answer, httpd.refusals = [], False, 0  # type: ignore[attr-defined]
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield httpd
    httpd.shutdown()
    httpd.server_close()


def test_requests_share_one_kept_connection(server):
    client = Client(f"http://127.0.0.1:{server.server_port}")
    for k in range(5):
        assert json.loads(client.request("GET", f"/x{k}")[1]) == {"path": f"/x{k}"}
    ports = {address[1] for _, address in server.requests}
    assert len(server.requests) == 5 and len(ports) == 1, server.requests


def test_a_connection_the_service_closed_is_opened_again(server):
    server.drop_after_answer = True
    client = Client(f"http://127.0.0.1:{server.server_port}")
    for k in range(4):
        assert json.loads(client.request("GET", f"/y{k}")[1]) == {"path": f"/y{k}"}
    assert [path for path, _ in server.requests] == [f"/y{k}" for k in range(4)]  # each answered once
    assert len({address[1] for _, address in server.requests}) == 4


def test_an_error_status_is_a_job_error_with_the_detail(server):
    client = Client(f"http://127.0.0.1:{server.server_port}")
    with pytest.raises(JobError, match="404: no such job") as info:
        client.request("GET", "/missing")
    assert info.value.status == 404 and info.value.detail == "no such job"


def test_a_base_path_is_kept_and_a_bad_url_refused(server):
    client = Client(f"http://127.0.0.1:{server.server_port}/nbar/")
    client.request("GET", "/v1/jobs")
    assert server.requests[-1][0] == "/nbar/v1/jobs"
    with pytest.raises(ValueError, match="must be http://host"):
        Client("ftp://example.org")


def test_a_503_with_retry_after_is_sent_again_after_that_long_while_the_budget_lasts(server):
    server.refusals = 2
    client = Client(f"http://127.0.0.1:{server.server_port}", retry_for_s=10)
    began = time.monotonic()
    assert json.loads(client.request("GET", "/busy")[1]) == {"path": "/busy"}
    waited = time.monotonic() - began
    assert [path for path, _ in server.requests] == ["/busy"] * 3 and 2.0 <= waited < 5.0, (server.requests, waited)
    server.refusals = 5
    impatient = Client(f"http://127.0.0.1:{server.server_port}", retry_for_s=1.5)  # room for one retry, not five
    with pytest.raises(JobError, match="503: past the wait bound") as info:
        impatient.request("GET", "/busy")
    assert info.value.status == 503 and server.refusals == 3
