"""The HTTP API (contract: ../shared/docs/contracts.md, "HTTP API"). `create_app(settings)` in
`gaitlab.app.api.main` builds it; routes live in `gaitlab.app.api.routes`, one module per resource."""
