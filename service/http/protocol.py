"""uvicorn's httptools protocol (the C parser: a request costs about a third of the pure-Python
h11's) with a header timeout and a connection limit, both set by `nbar serve`.

- A connection that has not sent a complete request head within `header_timeout_s`
  (NBAR_HEADER_TIMEOUT_S) of connecting, or of its previous answer, is closed. uvicorn times out
  only idle keep-alive connections, so slow clients could otherwise hold connections open forever.
- A connection opened while `max_connections` (NBAR_MAX_CONNECTIONS) others are open has its
  requests marked `OVER_LIMIT` in their scope: `door.Door` answers them 503 with Retry-After and
  closes it. The connections within the limit go on being served (uvicorn's own limit refuses
  every request of every connection once the count is past it, and without Retry-After)."""

from __future__ import annotations

import asyncio

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

#: The scope key of a request on a connection past the limit.
OVER_LIMIT = "nbar.over_limit"


class HeaderTimeoutProtocol(HttpToolsProtocol):
    #: seconds a client has to send a request's head
    header_timeout_s = 10.0
    #: open connections before new ones are refused (None: no limit)
    max_connections: int | None = None
    _head_timer: asyncio.TimerHandle | None = None
    _over_limit = False

    def _arm(self) -> None:
        self._disarm()
        self._head_timer = self.loop.call_later(self.header_timeout_s, self._expire)

    def _disarm(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _expire(self) -> None:
        self._head_timer = None
        if not self.transport.is_closing():
            self.transport.close()

    def connection_made(self, transport) -> None:
        super().connection_made(transport)  # counts this one in `connections`
        self._over_limit = self.max_connections is not None and len(self.connections) > self.max_connections
        self._arm()

    def on_headers_complete(self) -> None:
        self._disarm()  # a request head arrived: the app has it now
        if self._over_limit:
            self.scope[OVER_LIMIT] = True  # type: ignore[literal-required]
        super().on_headers_complete()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()  # the next request's head must arrive in time too

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)
