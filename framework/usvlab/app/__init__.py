"""Ring 4, the application: the Python API (:mod:`.api`), the ``usvlab`` command line
(:mod:`.cli`), the benchmarks and the documentation generator.  Imports every ring below.
"""
