"""`gaitlab token create --role ROLE [--name NAME]` (prints the new token once),
`gaitlab token list` (id, role, state, expiry, last use, name: never a character of a secret),
`gaitlab token revoke ID` (its web sessions end at once). `create --expires-days DAYS`."""

from __future__ import annotations

import argparse

from sqlalchemy import select

from gaitlab.app.core.config import load_settings
from gaitlab.app.core.security import create_token, revoke_token, token_usable
from gaitlab.app.db.models import Role, Token, iso_utc
from gaitlab.app.db.setup import open_database
from gaitlab.pipeline.errors import GaitlabError


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab token`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    create = actions.add_parser("create", help="create a token and print it (shown only once)")
    create.add_argument(
        "--role",
        required=True,
        choices=[r.value for r in Role],
        help="what the token may do (docs/service.md: admin, uploader, clinician, ci)",
    )
    create.add_argument("--name", default="", help="who or what the token is for")
    create.add_argument(
        "--expires-days",
        type=float,
        default=None,
        metavar="DAYS",
        help="refuse the token after this many days (default: until revoked)",
    )
    actions.add_parser("list", help="list tokens (never their secrets)")
    revoke = actions.add_parser("revoke", help="revoke a token by its id")
    revoke.add_argument("token_id", type=int, help="the id `gaitlab token list` shows")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    db = open_database(load_settings())
    try:
        if args.action == "create":
            with db.write() as session:
                if args.expires_days is not None and not 0 < args.expires_days <= 3650:
                    raise GaitlabError("--expires-days must be between 0 and 3650")
                _, secret = create_token(session, args.role, args.name, expires_days=args.expires_days)
            print(secret)
            return 0
        if args.action == "list":
            with db.read() as session:
                for t in session.scalars(select(Token).order_by(Token.id)):
                    state = "revoked" if t.revoked_at else "active" if token_usable(t) else "expired"
                    expires = iso_utc(t.expires_at) or "never"
                    used = iso_utc(t.last_used_at) or "never"
                    print(f"{t.id}\t{t.role.value}\t{state}\texpires {expires}\tlast used {used}\t{t.name}")
            return 0
        with db.write() as session:
            if not revoke_token(session, args.token_id):
                raise GaitlabError(
                    f"no active token with id {args.token_id}; `gaitlab token list` shows them"
                )
        print(f"token {args.token_id} revoked")
        return 0
    finally:
        db.dispose()
