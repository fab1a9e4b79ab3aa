"""The marine-magnetic processing chain between calibration and gridding.

Each step works on survey tables (:mod:`asvsim.data`) from a real boat exactly as on a
simulated one: segmentation into lines and ties, diurnal correction from a base station,
the anomaly (F minus the core field), crossover levelling and quality control.
docs/processing.md gives each step with its equations.
"""
