"""Gait from a `Trial`: lab axes, force plates, foot contacts, events, the half cycle."""
