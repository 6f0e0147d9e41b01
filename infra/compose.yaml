# The DressCode stack: a Prefect server on PostgreSQL, a CPU worker (pool "cpu"), a GPU worker (pool "gpu") and a
# Ray cluster (a head and workers), all sharing one data volume at /app/out (the deployments' outputs, relative to
# the repository at /app). infra/README.md walks through it.
#
#   ray get-auth-token --generate && cp ~/.ray/auth_token infra/ray_auth_token   # the Ray cluster's token, once
#   docker compose -f infra/compose.yaml up -d --build
#   docker compose -f infra/compose.yaml exec cpu-worker infra/create-pools
#   docker compose -f infra/compose.yaml exec cpu-worker prefect --no-prompt deploy --all --prefect-file infra/prefect.yaml
#   docker compose -f infra/compose.yaml up -d --scale ray-worker=4      # more Ray workers
#   export PREFECT_API_URL=http://localhost:4200/api
#
# The GPU worker needs the NVIDIA driver and the NVIDIA Container Toolkit on the host; on a host without a GPU,
# start the rest by name: docker compose -f infra/compose.yaml up -d postgres prefect-server cpu-worker ray-head ray-worker

x-cpu-image: &cpu-image
  image: dresscode-worker-cpu:latest
  build: {context: .., dockerfile: infra/worker-cpu.Dockerfile}

x-ray-env: &ray-env
  RAY_AUTH_TOKEN_PATH: /run/secrets/ray_auth_token   # the one token of the cluster and its clients

x-worker-env: &worker-env
  <<: *ray-env
  PREFECT_API_URL: http://prefect-server:4200/api
  RAY_ADDRESS: ray://ray-head:10001        # what the *-ray deployments (prefect-ray's RayTaskRunner) join

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: prefect
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-prefect}
      POSTGRES_DB: prefect
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U prefect"]
      interval: 5s
      retries: 10
    restart: unless-stopped

  prefect-server:
    image: prefecthq/prefect:3-python3.11
    command: prefect server start --host 0.0.0.0
    environment:
      PREFECT_API_DATABASE_CONNECTION_URL: postgresql+asyncpg://prefect:${POSTGRES_PASSWORD:-prefect}@postgres:5432/prefect
      PREFECT_SERVER_ANALYTICS_ENABLED: "false"
    ports: ["4200:4200"]
    depends_on:
      postgres: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://localhost:4200/api/health')"]
      interval: 5s
      retries: 20
    restart: unless-stopped

  cpu-worker:
    <<: *cpu-image
    command: prefect worker start --pool cpu --type process
    environment:
      <<: *worker-env
    volumes: [data:/app/out]
    secrets: [ray_auth_token]
    depends_on:
      prefect-server: {condition: service_healthy}
    restart: unless-stopped

  gpu-worker:
    image: dresscode-worker-gpu:latest
    build: {context: .., dockerfile: infra/worker-gpu.Dockerfile}
    command: prefect worker start --pool gpu --type process
    environment:
      <<: *worker-env
    volumes: [data:/app/out]
    secrets: [ray_auth_token]
    shm_size: 8gb                            # DataLoader workers and DDP pass tensors through /dev/shm
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia                 # the NVIDIA Container Toolkit's runtime
              count: all                     # or a number, or device_ids: ["0"]
              capabilities: [gpu]
    depends_on:
      prefect-server: {condition: service_healthy}
    restart: unless-stopped

  ray-head:
    <<: *cpu-image
    command: ray start --head --block --port=6379 --ray-client-server-port=10001 --dashboard-host=0.0.0.0
    environment:
      <<: *ray-env
      PREFECT_API_URL: http://prefect-server:4200/api   # Ray's tasks report their task runs to the server
    ports: ["8265:8265"]                      # the Ray dashboard
    volumes: [data:/app/out]
    secrets: [ray_auth_token]
    shm_size: 2gb                            # Ray's object store lives in /dev/shm
    restart: unless-stopped

  ray-worker:
    <<: *cpu-image
    command: ray start --address=ray-head:6379 --block
    environment:
      <<: *ray-env
      PREFECT_API_URL: http://prefect-server:4200/api
    volumes: [data:/app/out]
    secrets: [ray_auth_token]
    shm_size: 2gb
    deploy:
      replicas: 2
    depends_on: [ray-head]
    restart: unless-stopped

volumes:
  pgdata: {}
  data: {}

secrets:
  ray_auth_token: {file: ./ray_auth_token}   # infra/ray_auth_token (ignored by git): see the top of this file
