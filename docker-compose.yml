# gaitlab on one host: PostgreSQL, the API and two queue workers sharing an uploads volume.
#   POSTGRES_PASSWORD=… docker compose up -d
#   docker compose exec api cat /data/admin-token      # the first admin token
# The API is published on the host's loopback only; put a TLS-terminating proxy in front of it
# (then add "--proxy-headers", "--forwarded-allow-ips", "<proxy address>" to the api's command).
#
# Many hosts: the files go to an S3-compatible object store instead of the shared volume, so
# workers on other machines (same DATABASE_URL and GAITLAB_STORAGE_URL) see every upload:
#   AWS_ACCESS_KEY_ID=gaitlab AWS_SECRET_ACCESS_KEY=… GAITLAB_STORAGE_URL=s3://gaitlab/uploads \
#   GAITLAB_S3_ENDPOINT_URL=http://minio:9000 docker compose --profile s3 up -d
# (the `minio` service below, or leave it out and point the variables at the lab's own store).
# The uploads volume is then each container's local cache of the objects it has used.
services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: gaitlab
      POSTGRES_DB: gaitlab
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "gaitlab", "-d", "gaitlab"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  api:
    build: .
    command: ["gaitlab", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "0"]
    environment: &gaitlab-env
      DATABASE_URL: postgresql+psycopg://gaitlab:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/gaitlab
      GAITLAB_DATA_DIR: /data
      GAITLAB_MAX_UPLOAD_MB: ${GAITLAB_MAX_UPLOAD_MB:-200}
      GAITLAB_STORAGE_URL: ${GAITLAB_STORAGE_URL:-}            # empty: the uploads volume
      GAITLAB_S3_ENDPOINT_URL: ${GAITLAB_S3_ENDPOINT_URL:-}
      AWS_ACCESS_KEY_ID: ${AWS_ACCESS_KEY_ID:-}
      AWS_SECRET_ACCESS_KEY: ${AWS_SECRET_ACCESS_KEY:-}
      AWS_DEFAULT_REGION: ${AWS_DEFAULT_REGION:-us-east-1}
    volumes:
      - uploads:/data
    ports:
      - "127.0.0.1:8000:8000"
    depends_on:
      postgres:
        condition: service_healthy
    restart: unless-stopped

  worker-1:
    build: .
    command: ["gaitlab", "worker", "--concurrency", "1"]
    environment: *gaitlab-env
    volumes:
      - uploads:/data
    depends_on:                 # not on a healthy api: /health is 503 while jobs wait for workers
      postgres:
        condition: service_healthy
    healthcheck:
      disable: true
    stop_grace_period: 30s
    restart: unless-stopped

  worker-2:
    build: .
    command: ["gaitlab", "worker", "--concurrency", "1"]
    environment: *gaitlab-env
    volumes:
      - uploads:/data
    depends_on:                 # not on a healthy api: /health is 503 while jobs wait for workers
      postgres:
        condition: service_healthy
    healthcheck:
      disable: true
    stop_grace_period: 30s
    restart: unless-stopped

  minio:                        # only with --profile s3: an S3-compatible store for the uploads
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    profiles: ["s3"]
    command: ["server", "/objects"]
    environment:
      MINIO_ROOT_USER: ${AWS_ACCESS_KEY_ID:-}           # no default secret: unset, minio refuses to start
      MINIO_ROOT_PASSWORD: ${AWS_SECRET_ACCESS_KEY:-}
    volumes:
      - objects:/objects
    restart: unless-stopped

volumes:
  pgdata:
  uploads:
  objects:
