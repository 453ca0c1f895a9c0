# gaitlab on one host: PostgreSQL, the API and two queue workers sharing an uploads volume.
#   POSTGRES_PASSWORD=… docker compose up -d
#   docker compose exec api cat /data/admin-token      # the first admin token
# The API is published on the host's loopback only; put a TLS-terminating proxy in front of it.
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
    depends_on:
      api:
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
    depends_on:
      api:
        condition: service_healthy
    healthcheck:
      disable: true
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  pgdata:
  uploads:
