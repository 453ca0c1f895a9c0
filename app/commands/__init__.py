"""One module per `gaitlab` sub-command; each exposes `register(subparsers)`."""
