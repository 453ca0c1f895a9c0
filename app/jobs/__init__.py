"""The job queue (SQL, leases), the job kinds and the worker processes."""
