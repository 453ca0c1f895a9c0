"""The HTTP API (contract: ../shared/docs/contracts.md, "HTTP API"). `create_app(settings)` in
`app.api.main` builds it; routes live in `app.api.routes`, one module per resource."""
