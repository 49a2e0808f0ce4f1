"""Ring 3, the study: many runs through one pipeline (the batch engine, executors' results, the
result store, suites and variants), the metric plugins' evaluation, statistics, tables, reports,
Monte-Carlo batches and the conformance checks.  Imports the simulation and the contract.
"""
