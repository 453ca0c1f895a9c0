"""Synthetic trials with known answers, for tests (like numpy.testing). The product never imports this."""
