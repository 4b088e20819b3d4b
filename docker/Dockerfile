# nbar service: the wheel built (its compiled core by Cython and gcc) in a full Python 3.11 stage,
# installed in a slim one with a non-root user, uvicorn on 0.0.0.0.
# Build from the repository root: docker build -f docker/Dockerfile -t nbar .
# (.dockerignore at the root keeps the context to what is copied below.)
FROM python:3.11 AS build

WORKDIR /src
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY refine ./refine
COPY service ./service
# hadolint ignore=DL3013
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /wheels .

FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MPLBACKEND=Agg \
    NBAR_WORKERS=2

WORKDIR /app
COPY --from=build /wheels /wheels
# hadolint ignore=DL3013
RUN pip install --no-cache-dir /wheels/*.whl \
    && rm -r /wheels \
    && useradd --create-home --uid 10001 nbar

USER 10001
EXPOSE 8000
# /readyz, not /healthz: it is 503 while the pool cannot serve (starting, a worker being replaced)
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"]
STOPSIGNAL SIGTERM
CMD ["nbar", "serve", "--host", "0.0.0.0", "--port", "8000"]
