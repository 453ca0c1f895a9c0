"""The service's foundations: settings, tokens and roles, file storage, caches, the code version."""
