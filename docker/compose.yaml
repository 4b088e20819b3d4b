# The API (scale out with replicas behind any load balancer), Redis for the jobs, and workers
# that run them (scale with `docker compose up --scale worker=N`; a killed worker's chunks run
# again on another). Published on loopback only: put a reverse proxy (TLS) in front to expose it.
# Set the API key in docker/nbar.env (copy docker/nbar.env.example; the file is not in git).
services:
  redis:
    image: redis:7-alpine
    # AOF, fsync every second: a restart keeps the jobs, their answers and the queued chunks
    # (docs/jobs.md says what a Redis without persistence loses)
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "everysec", "--save", "60", "1000"]
    volumes:
      - redis-data:/data
    mem_limit: 2g
    cpus: 1.0
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 10s
      timeout: 3s
      retries: 5
    restart: unless-stopped
  worker:
    image: nbar:0.1.0
    command: ["nbar", "worker", "--threads", "2"]
    depends_on:
      redis:
        condition: service_healthy
    env_file:
      - path: nbar.env
        required: false
    environment:
      NBAR_JOBS_URL: "redis://redis:6379/0"
      NBAR_WORKERS: "2"
      NBAR_JOBS_HEARTBEAT_S: "10"
      NBAR_SHUTDOWN_GRACE_S: "20"
    stop_grace_period: 30s
    mem_limit: 6g
    cpus: 2.0
    pids_limit: 64
    restart: unless-stopped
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
      NBAR_JOBS_URL: "redis://redis:6379/0"
    depends_on:
      redis:
        condition: service_healthy
    stop_grace_period: 30s
    mem_limit: 6g
    shm_size: 1g  # large CSV/npy answers pass from the workers through /dev/shm (service/endpoints/spool.py)
    cpus: 2.0
    pids_limit: 64
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 20s
    restart: unless-stopped

volumes:
  redis-data:
