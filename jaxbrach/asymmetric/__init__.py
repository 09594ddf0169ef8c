"""Gaits without assumed symmetry: whole-stride shooting, its damped Newton and its batched
search."""
