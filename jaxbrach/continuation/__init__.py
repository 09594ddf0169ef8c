"""Continuation of gait families (pseudo-arclength on the shooting problem) and homotopy
between models."""
