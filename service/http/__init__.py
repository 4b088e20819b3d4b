"""The HTTP side: the FastAPI app and its lifespan (`app`), the middleware (`api_key`,
`body_limit`, `request_log`, `protocol`), the error handlers, dependencies, metrics and a
router per resource (`routers`)."""
