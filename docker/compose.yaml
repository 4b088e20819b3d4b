# One stateless service; scale out with replicas behind any load balancer.
services:
  nbar:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: nbar:0.1.0
    ports:
      - "8000:8000"
    environment:
      NBAR_WORKERS: "2"
      NBAR_QUEUE: "8"
      NBAR_MAX_LINKS: "20000"
      NBAR_REQUEST_TIMEOUT_S: "120"
      NBAR_REFINE_TIME_LIMIT_S: "30"
      # NBAR_API_KEY: "change-me"
      # NBAR_CORS_ORIGINS: '["https://design.example.org"]'
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 20s
    restart: unless-stopped
