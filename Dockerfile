# gaitlab service image: the API (`gaitlab serve`) or a queue worker (`gaitlab worker`).
# Runs as the unprivileged user `gaitlab`; data (uploads, SQLite, admin-token) under /data.
FROM python:3.11-slim

ARG GAITLAB_CODE_VERSION=docker
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    GAITLAB_DATA_DIR=/data \
    GAITLAB_CODE_VERSION=${GAITLAB_CODE_VERSION}

RUN useradd --create-home --uid 10001 --shell /usr/sbin/nologin gaitlab \
    && mkdir -p /data \
    && chown gaitlab:gaitlab /data \
    && chmod 0700 /data

WORKDIR /srv/gaitlab
COPY pyproject.toml README.md alembic.ini ./
COPY app ./app
COPY pipeline ./pipeline
COPY migrations ./migrations
RUN pip install --no-cache-dir -e '.[fast]'

USER gaitlab
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status == 200 else 1)"]
CMD ["gaitlab", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "0"]
