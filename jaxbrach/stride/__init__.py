"""The whole stride: the compiled stride map, strides simulated from a gait's start or a perturbed
one, and the catch speed's fit.
"""
