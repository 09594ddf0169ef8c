"""Stability of a gait and its family: Floquet multipliers, along a family, sensitivities and the
family's dimension.
"""
