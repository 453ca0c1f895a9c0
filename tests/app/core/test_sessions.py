"""Sessions that end (issue 15, item 7) on both engines: a web session is a server-side row, so a
cookie replayed after sign-out or after the token's revocation is refused at once; idle expiry;
token expiry; failed authentication is rate-limited with an audit line; `token list` shows no
character of a secret; behind a TLS proxy the cookie is Secure."""

from __future__ import annotations

import logging
from datetime import timedelta

from sqlalchemy import select, update

from gaitlab.app.core.security import create_token, revoke_token
from gaitlab.app.db.models import Token, WebSession, utcnow
from gaitlab.app.web import session_cookie

from svc_helpers import auth


def _sign_in(client, secret):
    return client.post(
        "/web/sign-in",
        data={"token": secret, "next": "/web/subjects"},
        headers={"Origin": str(client.base_url)},
        follow_redirects=False,
    )


def _signed_in(client, cookie) -> bool:
    r = client.get(
        "/web/subjects",
        cookies={session_cookie.COOKIE_NAME: cookie},
        headers={"Authorization": ""},
        follow_redirects=False,
    )
    return r.status_code == 200


def test_sign_out_ends_the_session_for_a_replayed_cookie(client, tokens, db):
    r = _sign_in(client, tokens["clinician"])
    assert r.status_code == 303, r.text
    cookie = r.cookies[session_cookie.COOKIE_NAME]
    assert tokens["clinician"] not in r.headers["set-cookie"]
    assert _signed_in(client, cookie)
    with db.read() as session:
        assert session.scalar(select(WebSession.token_id)) is not None
    out = client.post(
        "/web/sign-out",
        cookies={session_cookie.COOKIE_NAME: cookie},
        headers={"Origin": str(client.base_url)},
        follow_redirects=False,
    )
    assert out.status_code == 303
    assert not _signed_in(client, cookie), "the replayed cookie is refused after sign-out"
    with db.read() as session:
        assert session.scalar(select(WebSession.id)) is None


def test_revoking_the_token_ends_its_sessions_at_once(client, tokens, db):
    cookie = _sign_in(client, tokens["uploader"]).cookies[session_cookie.COOKIE_NAME]
    assert _signed_in(client, cookie)
    with db.write() as session:
        token_id = session.scalar(select(WebSession.token_id))
        assert revoke_token(session, token_id)
    assert not _signed_in(client, cookie)


def test_idle_and_absolute_expiry(client, tokens, db):
    cookie = _sign_in(client, tokens["clinician"]).cookies[session_cookie.COOKIE_NAME]
    with db.write() as session:
        session.execute(
            update(WebSession).values(
                last_seen_at=utcnow() - timedelta(seconds=session_cookie.IDLE_TIMEOUT_S + 5)
            )
        )
    assert not _signed_in(client, cookie), "idle too long"
    cookie = _sign_in(client, tokens["clinician"]).cookies[session_cookie.COOKIE_NAME]
    with db.write() as session:
        session.execute(
            update(WebSession).values(
                created_at=utcnow() - timedelta(seconds=session_cookie.SESSION_MAX_AGE_S + 5)
            )
        )
    assert not _signed_in(client, cookie), "past the absolute limit"


def test_a_sign_in_purges_the_rows_of_sessions_that_ended_without_a_sign_out(client, tokens, db):
    """Cookies never shown again leave their rows behind: the next sign-in deletes every row past
    its idle or absolute limit, and only those."""
    cookies = [_sign_in(client, tokens["clinician"]).cookies[session_cookie.COOKIE_NAME] for _ in range(4)]
    with db.read() as session:
        ids = list(session.scalars(select(WebSession.id).order_by(WebSession.created_at)))
    assert len(ids) == 4
    now = utcnow()
    with db.write() as session:
        idle = now - timedelta(seconds=session_cookie.IDLE_TIMEOUT_S + 5)
        old = now - timedelta(seconds=session_cookie.SESSION_MAX_AGE_S + 5)
        session.execute(update(WebSession).where(WebSession.id == ids[0]).values(last_seen_at=idle))
        session.execute(update(WebSession).where(WebSession.id == ids[1]).values(created_at=old))
        almost = now - timedelta(seconds=session_cookie.IDLE_TIMEOUT_S - 60)
        session.execute(update(WebSession).where(WebSession.id == ids[2]).values(last_seen_at=almost))
    _sign_in(client, tokens["uploader"])
    with db.read() as session:
        left = set(session.scalars(select(WebSession.id)))
    assert ids[0] not in left and ids[1] not in left, "the ended sessions' rows are gone"
    assert {ids[2], ids[3]} <= left and len(left) == 3, "live sessions (and the new one) stay"
    assert _signed_in(client, cookies[2]) and _signed_in(client, cookies[3])


def test_expired_token_is_refused_by_api_and_pages(client, db):
    with db.write() as session:
        token, secret = create_token(session, "clinician", "short", expires_days=1)
    assert client.get("/subjects", headers=auth(secret)).status_code == 200
    cookie = _sign_in(client, secret).cookies[session_cookie.COOKIE_NAME]
    assert _signed_in(client, cookie)
    with db.write() as session:
        session.execute(
            update(Token).where(Token.id == token.id).values(expires_at=utcnow() - timedelta(seconds=1))
        )
    client.app.state.principals.clear()
    r = client.get("/subjects", headers=auth(secret))
    assert r.status_code == 401 and "expired" in r.json()["detail"]
    assert not _signed_in(client, cookie)


def test_wrong_tokens_are_rate_limited_with_an_audit_line(client, caplog):
    caplog.set_level(logging.WARNING, logger="gaitlab.audit")
    wrong = "glt_" + "x" * 43
    statuses = [client.get("/subjects", headers=auth(wrong)).status_code for _ in range(12)]
    assert statuses[:10] == [401] * 10 and statuses[10:] == [429, 429]
    lines = [r.getMessage() for r in caplog.records if r.name == "gaitlab.audit"]
    assert len(lines) == 10 and all("action=auth.failed" in line and "x" * 10 not in line for line in lines)
    page = _sign_in(client, wrong)
    assert page.status_code == 401  # the pages share the limiter


def test_cookie_is_secure_behind_a_tls_proxy(client, tokens):
    r = client.post(
        "https://testserver/web/sign-in",
        data={"token": tokens["admin"], "next": "/web"},
        headers={"Origin": "https://testserver"},
        follow_redirects=False,
    )
    assert r.status_code == 303, r.text
    assert "secure" in r.headers["set-cookie"].lower()


def test_token_list_shows_no_secret_characters(tmp_path, capsys, monkeypatch, database_url):
    from gaitlab.app.cli.main import main

    monkeypatch.setenv("GAITLAB_DATA_DIR", str(tmp_path / "d"))
    monkeypatch.setenv("DATABASE_URL", database_url)
    assert main(["token", "create", "--role", "ci", "--name", "robot", "--expires-days", "30"]) == 0
    secret = capsys.readouterr().out.strip()
    assert main(["token", "list"]) == 0
    listing = capsys.readouterr().out
    assert "robot" in listing and "expires 20" in listing
    body = secret.removeprefix("glt_")
    assert not any(body[i : i + 4] in listing for i in range(len(body) - 3)), listing
