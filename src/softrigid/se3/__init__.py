"""The SE(3) kernel: Lie-group operations (:mod:`.lie`), first moments of constant-strain rod
pieces (:mod:`.rod`) and their generated series tables (:mod:`._series`, from ``tools/gen_series.py``).

It knows nothing of fingers.
"""
