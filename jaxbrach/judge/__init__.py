"""Judging a solved gait: verification on its simulated stride, descriptors, gibbon-likeness and
the solution report.
"""
