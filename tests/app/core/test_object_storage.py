"""The object-store back-end (S3-compatible) against a real S3 server the test starts itself
(moto's ThreadedMotoServer, an HTTP server speaking the S3 protocol on a local port): two "hosts"
with their own local caches share the files through the bucket; an upload stored on one is
processed by a worker of the other; check-integrity re-hashes the objects and finds a corrupt one.
Plus the local store's reconciliation: temporary files swept, orphans found and removed."""

from __future__ import annotations

import io
import os
import time

import pytest
from sqlalchemy import text

from gaitlab.app.core.storage import ObjectStorage, Storage, StorageUnavailable, storage_for
from gaitlab.app.services import integrity
from tests.conftest import real_trial_path

moto_server = pytest.importorskip("moto.server", reason="moto[server] (test extra) starts the S3 server")
boto3 = pytest.importorskip("boto3", reason="boto3 (the s3 extra) is the S3 client")


@pytest.fixture(scope="module")
def s3_endpoint():
    from svc_helpers import free_port

    port = free_port()
    server = moto_server.ThreadedMotoServer(ip_address="127.0.0.1", port=port)
    server.start()
    old = {k: os.environ.get(k) for k in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_DEFAULT_REGION")}
    os.environ.update(AWS_ACCESS_KEY_ID="test", AWS_SECRET_ACCESS_KEY="test", AWS_DEFAULT_REGION="us-east-1")
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.stop()
        for key, value in old.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.fixture
def bucket(s3_endpoint):
    name = f"gaitlab-{time.monotonic_ns()}"
    boto3.client("s3", endpoint_url=s3_endpoint).create_bucket(Bucket=name)
    return name


def _host(tmp_path, name, bucket, endpoint):
    return ObjectStorage(tmp_path / name / "uploads", bucket, "site-a", endpoint_url=endpoint)


def test_two_hosts_share_files_through_the_bucket(tmp_path, bucket, s3_endpoint):
    api_host, worker_host = (_host(tmp_path, n, bucket, s3_endpoint) for n in ("api", "worker"))
    data = real_trial_path("PiG_Calibration3_FF.c3d").read_bytes()
    stored = api_host.put_stream(io.BytesIO(data), max_bytes=len(data))
    assert stored.created
    key = api_host.key(stored.sha256)
    assert key.startswith("site-a/") and key.endswith(stored.sha256)
    head = boto3.client("s3", endpoint_url=s3_endpoint).head_object(Bucket=bucket, Key=key)
    assert head["ContentLength"] == len(data)
    assert not worker_host._local(stored.sha256).exists()
    local = worker_host.path_for(stored.sha256)  # fetched into the other host's cache
    assert local.read_bytes() == data and oct(local.stat().st_mode & 0o777) == "0o400"
    assert worker_host.exists(stored.sha256)
    again = worker_host.put_stream(io.BytesIO(data), max_bytes=len(data))
    assert again.sha256 == stored.sha256 and not again.created
    assert [sha for sha, _ in worker_host.stored_hashes()] == [stored.sha256]


def test_a_corrupt_object_is_refused_and_reported(tmp_path, bucket, s3_endpoint, db, settings):
    store = _host(tmp_path, "a", bucket, s3_endpoint)
    stored = store.put_bytes(b"some trial bytes")
    boto3.client("s3", endpoint_url=s3_endpoint).put_object(
        Bucket=bucket, Key=store.key(stored.sha256), Body=b"tampered"
    )
    other = _host(tmp_path, "b", bucket, s3_endpoint)
    with pytest.raises(StorageUnavailable, match="does not match its sha256"):
        other.path_for(stored.sha256)
    assert not other._local(stored.sha256).exists() and not list(other.root.glob(".upload-*"))
    assert store.rehash(stored.sha256) != stored.sha256


def test_an_unreachable_object_store_is_unavailable(tmp_path):
    from svc_helpers import free_port

    store = ObjectStorage(tmp_path / "u", "b", endpoint_url=f"http://127.0.0.1:{free_port()}")
    store.client.meta.config.retries = {"max_attempts": 1}
    with pytest.raises(StorageUnavailable, match="GAITLAB_S3_ENDPOINT_URL"):
        store.put_bytes(b"x")


def test_settings_pick_the_backend(tmp_path, bucket, s3_endpoint, settings):
    assert type(storage_for(settings)) is Storage
    chosen = storage_for(settings.with_overrides(storage_url=f"s3://{bucket}/p", s3_endpoint_url=s3_endpoint))
    assert isinstance(chosen, ObjectStorage) and chosen.bucket == bucket and chosen.prefix == "p"


def test_processing_through_the_object_store(tmp_path, bucket, s3_endpoint, database_url):
    """Upload through the API on one 'host', process with a worker whose data dir is another."""
    from fastapi.testclient import TestClient

    from gaitlab.app.api.main import create_app
    from gaitlab.app.core.security import create_token
    from gaitlab.app.db.setup import open_database
    from gaitlab.app.jobs.worker import drain

    from svc_helpers import auth, fast_settings

    common = {"storage_url": f"s3://{bucket}/lab", "s3_endpoint_url": s3_endpoint}
    api = fast_settings(tmp_path / "api", database_url, **common)
    worker = fast_settings(tmp_path / "worker", database_url, **common)
    db = open_database(api)
    with db.write() as session:
        _, secret = create_token(session, "admin")
    data = real_trial_path("PiG_Calibration3_FF.c3d").read_bytes()
    try:
        with TestClient(create_app(api), raise_server_exceptions=False) as client:
            client.headers.update(auth(secret))
            assert (
                client.post("/subjects", json={"id": "S1", "height_m": 1.7, "mass_kg": 70}).status_code == 201
            )
            up = client.post(
                "/subjects/S1/trials",
                params={"kind": "static"},
                files={"file": ("cal.c3d", data, "application/octet-stream")},
            )
            assert up.status_code == 201, up.text
            assert drain(worker) >= 1
            trial = client.get(f"/trials/{up.json()['trial_id']}").json()
        assert trial["state"] == "processed", trial
        assert list((worker.uploads_dir).rglob(up.json()["sha256"])), "fetched by the worker host"
        report = integrity.check(worker, db)
        assert report.clean and report.rehashed == 1, report.as_dict()
    finally:
        db.dispose()


def test_local_sweep_removes_temp_files_and_old_orphans(settings, db):
    store = Storage(settings.uploads_dir)
    kept = store.put_bytes(b"an orphan: its row was never written")
    (settings.uploads_dir / ".upload-left-by-kill-9").write_bytes(b"x" * 1000)
    report = integrity.check(settings, db)
    assert report.orphans == [kept.sha256] and not report.clean
    assert integrity.startup_sweep(settings, db).temp_files == [".upload-left-by-kill-9"]
    assert store.exists(kept.sha256), "a young orphan may be an upload in flight: kept"
    old = time.time() - integrity.ORPHAN_AGE_S - 10
    os.utime(store.path_for(kept.sha256), (old, old))
    assert integrity.startup_sweep(settings, db).orphans_removed == [kept.sha256]
    assert not store.exists(kept.sha256) and integrity.check(settings, db).clean


def test_folders_and_files_are_private(settings):
    stored = Storage(settings.uploads_dir).put_bytes(b"patient data")
    assert oct(settings.uploads_dir.stat().st_mode & 0o777) == "0o700"
    assert oct(stored.path.parent.stat().st_mode & 0o777) == "0o700"
    assert oct(stored.path.stat().st_mode & 0o777) == "0o400"


def test_sqlite_files_are_0600(tmp_path):
    from gaitlab.app.db.setup import open_database

    from svc_helpers import fast_settings

    settings = fast_settings(tmp_path / "data", "")
    db = open_database(settings)
    with db.write() as session:
        session.execute(text("SELECT 1"))
    db.dispose()
    modes = {p.name: oct(p.stat().st_mode & 0o777) for p in settings.data_dir.glob("gaitlab.sqlite3*")}
    assert modes and set(modes.values()) == {"0o600"}, modes
    assert oct(settings.data_dir.stat().st_mode & 0o777) == "0o700"
