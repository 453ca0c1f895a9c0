"""Planar rigid-chain dynamics (thesis Chapters 3–5): models as data, algorithms as free functions."""
