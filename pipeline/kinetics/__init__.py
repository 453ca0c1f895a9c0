"""Measured kinetics: GRF per foot, leg inverse dynamics, the half cycle's joint moments."""
