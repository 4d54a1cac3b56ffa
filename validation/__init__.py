"""Independent references for softrigid (not part of the installed package).

Importable from the repository root as ``validation`` (the tests do so with pytest's
``pythonpath = ["."]``): :mod:`validation.continuum` (elastica and Cosserat continuum
references), :mod:`validation.run` (the convergence study), :mod:`validation.mujoco_statics`
(MuJoCo statics of an exported MJCF). The scripts also run as ``python validation/run.py``.
"""
