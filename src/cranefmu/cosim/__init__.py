"""The co-simulation side: the fmpy-based master, scenario configs, results, SSP/OSP.

Runs in the master process only; never bundled into an FMU.
"""
