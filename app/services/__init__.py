"""What the service does, one module per resource: subjects, trials, fits, reports, regressions."""
