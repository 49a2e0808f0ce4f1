"""Ring 2, the simulation: scenarios loaded and validated, the registry of plugins, the engine and
its closed-loop vessels, one run's result and figures.  Imports the contract only.
"""
