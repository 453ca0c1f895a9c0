"""The `gaitlab` command line: one module per subcommand."""
