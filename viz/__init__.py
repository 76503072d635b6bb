"""Visualization: matplotlib figures (``viz.figures``) and Rerun recordings (``viz.rerun``).

``viz`` only reads results (records, runs, tables); it never drives a simulation.
"""
