"""The built-in components the core's commands use when told nothing else, named in one table.

The core imports no plugin: where a command needs a component by default (the policies
``usvlab compare`` runs, the sampler of ``usvlab montecarlo``, the variants of ``usvlab
ablation``), it names it here and looks it up in the registry like any other, so a third-party
package could stand in for it.
"""

from __future__ import annotations

#: The component a scenario uses for each family it leaves unnamed, and the evaluation plugins a
#: command uses unless told otherwise (the families' ``default``, :mod:`usvlab.contract.families`).
FAMILY_DEFAULTS: dict[str, str] = {
    "plant": "fossen3dof",
    "traffic": "constant_velocity",
    "guidance": "los",
    "avoidance": "none",
    "controller": "pd",
    "sensor": "ground_truth",
    "tracker": "none",
    "metric": "core",
    "generator": "colreg",
    "executor": "local",
    "reward": "colreg",
}
#: The traffic model ``usvlab ais`` reads recordings with (a :class:`usvlab.contract.components.RecordedTraffic`).
RECORDED_TRAFFIC = "ais_replay"
#: The avoidance policy that passes the guidance through (the baseline run of the efficiency metrics).
NO_AVOIDANCE = "none"

#: The policies of ``compare``, ``paper``, ``batch`` and Monte-Carlo specs: the paper's method
#: and its two baselines.
DEFAULT_POLICIES: tuple[str, ...] = ("pvo", "vo", "sbg_srf")
#: The policies of ``usvlab sweep``: the two velocity-obstacle methods whose parameters a sweep varies.
SWEEP_POLICIES: tuple[str, ...] = ("pvo", "vo")
#: The scenario generator of the suites ``usvlab bench`` times batches on.
SUITE_GENERATOR = "colreg"
#: The scenario generator that draws the samples of ``usvlab montecarlo``.
MONTE_CARLO_GENERATOR = "random_encounters"
#: The bundled policies file (a template folder's file, see :mod:`usvlab.sim.templates`) holding the
#: variants of ``usvlab ablation``.
ABLATION_VARIANTS = "ablation/variants.yaml"
#: The disturbances of ``usvlab bench``'s world figures (``realtime_factor_world``): a 0.5 m/s current and a
#: 10 m/s wind (directions rad, the current's where it flows to, the wind's where it blows from).
BENCH_DISTURBANCES: tuple[dict[str, object], ...] = (
    {"kind": "current", "params": {"speed": 0.5, "direction": 1.0}},
    {"kind": "wind", "params": {"speed": 10.0, "direction": 2.0}},
)
#: The prediction modes of the default policy the world figures time.
BENCH_PREDICTION_MODES: tuple[str, ...] = ("ignore", "true", "estimated")
