# One stateless service; scale out with replicas behind any load balancer.
# Published on loopback only: put a reverse proxy (TLS) in front to expose it. Set the API key
# in docker/nbar.env (copy docker/nbar.env.example; the file is not in git).
services:
  nbar:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: nbar:0.1.0
    ports:
      - "127.0.0.1:8000:8000"
    env_file:
      - path: nbar.env
        required: false
    environment:
      NBAR_WORKERS: "2"
      NBAR_QUEUE: "8"
      NBAR_MAX_LINKS: "20000"
      NBAR_REQUEST_TIMEOUT_S: "120"
      NBAR_REFINE_TIME_LIMIT_S: "30"
      NBAR_SHUTDOWN_GRACE_S: "20"
    stop_grace_period: 30s
    mem_limit: 6g
    cpus: 2.0
    pids_limit: 64
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 20s
    restart: unless-stopped
