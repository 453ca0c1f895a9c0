"""gaitlab's service around the pipeline: the CLI, HTTP API, database, job queue and workers."""
