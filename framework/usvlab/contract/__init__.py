"""Ring 1, the contract: everything a plugin codes against, and nothing else.

The component base classes and the data they exchange (:mod:`.components`), the evaluation
plugins' bases (:mod:`.extensions`), the hook specifications (:mod:`.hookspecs`), the families
(:mod:`.families`), and the toolkit a plugin may use: kinematics, CPA and the COLREG
classification, integrators and the reference closed-loop rollout, the trajectory table's layout
and the run metrics computed from it (:mod:`.trajectory`), atomic file output and folder names
(:mod:`.storage`, :mod:`.names`), the errors, the defaults table and the version.

Modules here import only each other (an import-linter contract in ``make test``); plugins import
only from here and from the package root ``usvlab``.
"""
