"""The ``usvlab`` command line (typer): every command is a thin shell over :mod:`usvlab.app.api`.

The commands import the API (the whole study ring, pandas, pyarrow) when they run, not when the
command line is built, so ``usvlab --help`` and the plugin listings start at once.
"""

from __future__ import annotations

import functools
import inspect
import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from pydantic import ValidationError

from ..contract.defaults import DEFAULT_POLICIES, FAMILY_DEFAULTS, SWEEP_POLICIES
from ..contract.errors import ConfigError, OutputError, SimulationError, UsvlabError
from ..contract.families import ALL_FAMILIES, FAMILIES
from ..contract.storage import atomic_write_json, folder_lock
from ..sim.config import MAX_SEED, apply_overrides
from ..sim.reference import component_table
from ..sim.registry import default_registry
from ..sim.templates import list_templates, template_path
from ..study.batch import DEFAULT_RUN_TIMEOUT, Interrupted
from ..study.conformance import check_component, plugin_problems
from ..study.tables import markdown_table

#: The ``--avoidance`` defaults (usvlab.contract.defaults), as the option spells them.
DEFAULT_POLICY_LIST = ",".join(DEFAULT_POLICIES)
SWEEP_POLICY_LIST = ",".join(SWEEP_POLICIES)

app = typer.Typer(
    name="usvlab",
    help="usvlab: compose, validate and run USV collision-avoidance scenarios.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

SetOpt = Annotated[Optional[list[str]], typer.Option("--set", "-s", help="override a field: dotted.path=value (repeatable)")]
WorkersOpt = Annotated[int, typer.Option("--workers", "--jobs", min=0, help="parallel runs (0: one process per core)")]
PoliciesOpt = Annotated[str, typer.Option(help="comma-separated avoidance policies")]
VariantsOpt = Annotated[
    str,
    typer.Option(
        "--avoidance",
        help="comma-separated policies or named variants: pvo,pvo_d30=pvo:{d_min: 30},vo, or a policies file (YAML)",
    ),
]
FiguresOpt = Annotated[bool, typer.Option(help="write the PNG figures")]


#: Exit code after Ctrl-C or SIGTERM (128 + SIGINT, as a shell reports it).
INTERRUPTED_EXIT = 130


def _fail(message: str, code: int) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def handle_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn usvlab errors into a message on stderr and a non-zero exit code (no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Interrupted as exc:
            _fail(f"{exc}; the tables hold them", INTERRUPTED_EXIT)
        except KeyboardInterrupt:
            _fail("interrupted", INTERRUPTED_EXIT)
        except ConfigError as exc:
            _fail(str(exc), 2)
        except SimulationError as exc:
            _fail(str(exc), 3)
        except OutputError as exc:
            _fail(str(exc), 4)
        except UsvlabError as exc:
            _fail(str(exc), 2)
        except BrokenPipeError:  # the reader of our output went away (``usvlab plugins | head``): click ends quietly
            raise
        except OSError as exc:  # unwritable output folder, a file where a folder should be, full disk
            where = f" ({exc.filename})" if exc.filename else ""
            _fail(f"cannot write the outputs: {exc.strerror or exc}{where}", 4)
        except ValidationError as exc:  # parameters a plugin validates itself, past usvlab's own checks
            lines = [f"  {'.'.join(map(str, e['loc'])) or '<root>'}: {e['msg']}" for e in exc.errors()]
            _fail(f"invalid {exc.title}:\n" + "\n".join(lines), 2)

    return wrapper


def component_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Give a command one ``--<family>`` option per component family; they arrive as ``kinds``."""
    sig = inspect.signature(fn, eval_str=True)
    params = [p for p in sig.parameters.values() if p.name != "kinds"]
    extra = [
        inspect.Parameter(
            name,
            inspect.Parameter.KEYWORD_ONLY,
            default=None,
            annotation=Annotated[
                Optional[str],
                typer.Option(f"--{name}", help=f"{fam.description}: component kind (shortcut for components.{name}.kind)"),
            ],
        )
        for name, fam in FAMILIES.items()
    ]

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        kinds = {name: kwargs.pop(name, None) for name in FAMILIES}
        return fn(*args, kinds=kinds, **kwargs)

    wrapper.__signature__ = sig.replace(parameters=params + extra)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in params + extra}
    return wrapper


def _policies(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def _workers(n: int) -> int | None:
    return n or None


def _components_line(sc: Any) -> str:
    return " ".join(f"{f}={sc.component(f).kind}" for f in FAMILIES)


@app.command()
@handle_errors
@component_options
def run(
    scenario: Annotated[Path, typer.Argument(help="scenario file (YAML or TOML)")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/<name>)")] = None,
    set_: SetOpt = None,
    figures: FiguresOpt = True,
    animate: Annotated[bool, typer.Option("--animate", help="also write animation.gif (as 'usvlab animate' does)")] = False,
    kinds: Optional[dict[str, Optional[str]]] = None,
) -> None:
    """Run one scenario and write config.yaml, trajectory.parquet, metrics.json and figures."""
    from . import api

    sc = api.load(scenario, set_ or [], kinds=kinds)
    out = out or Path("runs") / sc.name
    with folder_lock(out):  # a second run into the same folder is refused, not mixed in
        result = api.run(sc)
        result.save(out, figures=figures)
        if animate:
            from ..sim.animation import ANIMATION_NAME
            from ..sim.animation import animate as write_animation

            write_animation(result.scenario, result.trajectory, out / ANIMATION_NAME)
    m = result.metrics
    dmin = "n/a" if m.min_distance is None else f"{m.min_distance:.2f} m"
    goal = f"reached at {m.time_to_goal:.1f} s" if m.reached_goal and m.time_to_goal is not None else "not reached"
    typer.echo(
        f"{sc.name} [{m.avoidance}]: min distance {dmin} (d_min {m.d_min:g} m), "
        f"safety {'VIOLATED' if m.safety_violated else 'kept'}, collided {m.collided}, goal {goal}, "
        f"{m.sim_time:.1f} s simulated in {m.wall_time:.2f} s -> {out}"
    )


@app.command("animate")
@handle_errors
def animate_cmd(
    run_dir: Annotated[Path, typer.Argument(help="a run folder (usvlab run, or a kept run of usvlab batch --keep-runs)")],
    out: Annotated[
        Optional[Path],
        typer.Option(
            "--out",
            "-o",
            help="the film, .gif or .mp4 (MP4 needs the optional extra 'animation': imageio, imageio-ffmpeg); "
            "default RUN_DIR/animation.gif",
        ),
    ] = None,
    fps: Annotated[float, typer.Option(help="frames per second of film")] = 10.0,
    speed: Annotated[float, typer.Option(help="seconds of simulation per second of film")] = 10.0,
    trail: Annotated[float, typer.Option(help="seconds of track drawn behind each vessel")] = 30.0,
) -> None:
    """Animate a run: vessels, the d_min circle, trails, the route, time and mode (one frame per speed/fps s)."""
    from ..sim.animation import animate_run

    path = animate_run(run_dir, out, fps=fps, speed=speed, trail=trail)
    typer.echo(f"wrote {path}")


@app.command()
@handle_errors
@component_options
def validate(
    scenario: Annotated[Path, typer.Argument(help="scenario file (YAML or TOML)")],
    set_: SetOpt = None,
    show: Annotated[bool, typer.Option(help="print the resolved config")] = False,
    kinds: Optional[dict[str, Optional[str]]] = None,
) -> None:
    """Check a scenario file; print what it resolves to."""
    from . import api

    sc = api.load(scenario, set_ or [], kinds=kinds)
    typer.echo(
        f"{scenario}: valid scenario {sc.name!r}: {sc.duration:g} s at dt {sc.dt:g} s, "
        f"{len(sc.obstacles)} obstacle(s); {_components_line(sc)}"
    )
    if show:
        typer.echo(sc.to_yaml())


@app.command()
@handle_errors
@component_options
def compose(
    output: Annotated[Path, typer.Option("--output", "-o", help="where to write the composed YAML")],
    from_: Annotated[Optional[Path], typer.Option("--from", help="start from this scenario file")] = None,
    template: Annotated[Optional[str], typer.Option(help="start from a bundled template (see 'usvlab templates')")] = None,
    name: Annotated[Optional[str], typer.Option(help="scenario name")] = None,
    force: Annotated[bool, typer.Option("--force", help="replace the --output file if it exists")] = False,
    set_: SetOpt = None,
    kinds: Optional[dict[str, Optional[str]]] = None,
) -> None:
    """Mix components into a complete scenario and write it with every default spelled out.

    The file is written atomically and only over a regular file (an existing one with --force); a
    symbolic link is written through.
    """
    from . import api

    if from_ is not None and template is not None:
        raise UsvlabError("give either --from or --template, not both")
    base = from_ if from_ is not None else template_path(template or "paper/head_on")
    sc = api.compose(base, output, name=name, overrides=set_ or [], kinds=kinds, force=force)
    typer.echo(f"wrote {output}: {sc.name!r} with {_components_line(sc)}")


@app.command()
@handle_errors
def templates() -> None:
    """List the bundled scenario templates."""

    found = list_templates()
    width = max((len(n) for n in found), default=0)
    for name, path in found.items():
        typer.echo(f"{name:{width}s}  {path}")


#: Exit code of a multi-run command some of whose runs failed (the others' outputs are written).
SOME_RUNS_FAILED = 5


def _finish(outcomes: Any, out: Path) -> None:
    """Name every failed run and exit with :data:`SOME_RUNS_FAILED` if there is one."""
    failed = [o for o in outcomes if not o.ok]
    for o in failed:
        where = f" (see {o.out_dir / 'error.txt'})" if o.out_dir is not None else ""
        typer.echo(f"failed: {o.scenario} [{o.avoidance}]: {o.error}{where}", err=True)
    typer.echo(f"outputs in {out}")
    if failed:
        typer.echo(f"error: {len(failed)} of {len(outcomes)} run(s) failed", err=True)
        raise typer.Exit(SOME_RUNS_FAILED)


def _print_outcomes(outcomes: Any, frame: Any, out: Path) -> None:

    typer.echo(markdown_table(frame))
    _finish(outcomes, out)


@app.command("compare")
@handle_errors
def compare_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario file")],
    avoidance: VariantsOpt = DEFAULT_POLICY_LIST,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/compare/<name>)")] = None,
    set_: SetOpt = None,
    workers: WorkersOpt = 0,
    figures: FiguresOpt = True,
) -> None:
    """Run several avoidance policies on one scenario: each run's outputs, a metrics table and overlaid figures."""
    from . import api

    sc = api.load(scenario, set_ or [])
    out = out or Path("runs") / "compare" / sc.name
    with BatchProgress("compare") as bar:
        outcomes, frame = api.compare(sc, avoidance, out, workers=_workers(workers), figures=figures, progress=bar)
    _print_outcomes(outcomes, frame, out)


@app.command("sweep")
@handle_errors
def sweep_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario file")],
    vary: Annotated[list[str], typer.Option(help="dotted.path=v1,v2,... (repeatable; Cartesian product)")],
    avoidance: PoliciesOpt = SWEEP_POLICY_LIST,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/sweep/<name>)")] = None,
    set_: SetOpt = None,
    workers: WorkersOpt = 0,
    figures: Annotated[bool, typer.Option(help="write every run's PNG figures")] = False,
) -> None:
    """Parameter study: every combination of the --vary values with every policy, one table."""
    from . import api

    sc = api.load(scenario, set_ or [])
    out = out or Path("runs") / "sweep" / sc.name
    outcomes, _ = api.sweep(sc, _policies(avoidance), vary, out, workers=_workers(workers), figures=figures)
    typer.echo((out / "sweep.md").read_text())
    _finish(outcomes, out)


@app.command()
@handle_errors
def paper(
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/paper"),
    avoidance: PoliciesOpt = DEFAULT_POLICY_LIST,
    reading: Annotated[
        str, typer.Option(help="frame reading of the paper's tables: ned (x north), enu (x east), or both")
    ] = "both",
    workers: WorkersOpt = 0,
    figures: FiguresOpt = True,
) -> None:
    """Reproduce the paper: its four scenarios (Tables 3-4) with every policy, figures and one summary table."""
    from . import api

    with BatchProgress("paper") as bar:
        outcomes, frame = api.paper(
            out, policies=avoidance, reading=reading, workers=_workers(workers), figures=figures, progress=bar
        )
    _print_outcomes(outcomes, frame, out)


@app.command()
@handle_errors
def ablation(
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/ablation"),
    workers: WorkersOpt = 0,
) -> None:
    """Decision ablation: paper-literal vs persistent decisions vs defaults for vo and pvo, and sbg_srf,
    on the paper's scenarios and the canonical suite; one summary table."""
    from . import api

    summary = api.ablation(out, workers=_workers(workers))
    typer.echo(summary.to_markdown(index=False, floatfmt=".2f"))
    typer.echo(f"outputs in {out}")


@app.command()
@handle_errors
def montecarlo(
    spec: Annotated[Path, typer.Argument(help="Monte-Carlo spec file (see scenarios/montecarlo/)")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/montecarlo/<name>)")] = None,
    runs: Annotated[Optional[int], typer.Option(help="override the number of samples")] = None,
    set_: SetOpt = None,
    workers: WorkersOpt = 0,
    figures: Annotated[bool, typer.Option(help="write every run's PNG figures (slow)")] = False,
) -> None:
    """Random encounters: every sample with every policy, rates with confidence intervals, paired comparison."""
    from . import api

    overrides = ([f"runs={runs}"] if runs else []) + list(set_ or [])
    with BatchProgress("Monte-Carlo batch") as bar:
        outcomes, _, where = api.montecarlo(
            spec, out, overrides=overrides, workers=_workers(workers), figures=figures, progress=bar
        )
    typer.echo((where / "summary.md").read_text())
    _finish(outcomes, where)


@app.command()
@handle_errors
def bench(
    quick: Annotated[bool, typer.Option(help="short measurement (for smoke tests)")] = False,
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="also write the JSON here")] = None,
    large: Annotated[
        int, typer.Option(min=0, help="also time a batch of this many generated scenarios x (pvo, vo, sbg_srf) on every core")
    ] = 0,
) -> None:
    """Measure the hot paths and print the figures as JSON (see usvlab.app.bench)."""
    from .bench import run_benchmarks

    figures = run_benchmarks(quick=quick, large=large)
    typer.echo(json.dumps(figures, indent=2))
    if output is not None:
        atomic_write_json(output, figures)


@app.command()
@handle_errors
def plugins(
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    family: Annotated[Optional[str], typer.Option(help="only this family")] = None,
) -> None:
    """Every registered component by family: package, version and parameters."""

    reg = default_registry()
    data = component_table(reg, [family] if family else None)
    failed = [{"entry_point": x.entry_point, "package": x.package, "error": x.error} for x in reg.failed]
    if as_json:
        typer.echo(json.dumps({"components": data, "failed_plugins": failed}, indent=2, default=str))
        return
    for f, comps in data.items():
        typer.echo(f"{f}:")
        for c in comps:
            typer.echo(f"  {c['kind']}  ({c['package']} {c['version']}, plugin {c['plugin']!r})  {c['doc']}")
            for p in c["params"]:
                typer.echo(f"      {p['name']}: {p['type']} = {p['default']!r}  {p['description']}")
    for x in failed:
        typer.echo(f"failed plugin {x['entry_point']!r} from {x['package']}: {x['error']}", err=True)


@app.command()
@handle_errors
def check(
    components: Annotated[
        Optional[list[str]], typer.Argument(help="FAMILY/KIND items (default: every registered component)")
    ] = None,
) -> None:
    """Run the conformance checks on registered components; exit code 1 if any fails or a plugin failed to load."""

    reg = default_registry()
    items = []

    for item in components or [f"{f}/{n}" for f in ALL_FAMILIES for n in reg.names(f)]:
        if "/" not in item:
            raise UsvlabError(f"expected FAMILY/KIND (e.g. avoidance/pvo), got {item!r}")
        fam, kind = item.split("/", 1)
        items.append((fam, kind))
    failed = 0
    for family, kind in items:
        problems = check_component(reg, family, kind)
        info = reg.info(family, kind)
        typer.echo(f"{'ok  ' if not problems else 'FAIL'} {family}/{kind} ({info.package} {info.version})")
        for p in problems:
            typer.echo(f"       - {p}")
        failed += bool(problems)
    broken = plugin_problems(reg)
    for line in broken:
        typer.echo(f"FAIL {line}")
    if failed or broken:
        typer.echo(f"{failed} component(s) failed the conformance checks, {len(broken)} plugin(s) failed to load", err=True)
        raise typer.Exit(1)


class BatchProgress:
    """Progress of a batch: a rich bar (counts, rate, ETA, failures) on a terminal, quiet lines otherwise."""

    def __init__(self, label: str) -> None:
        import sys
        import time

        self.label = label
        self.tty = sys.stderr.isatty()
        self.t0 = time.monotonic()
        self.last_line = 0.0
        self.bar: Any = None
        self.task: Any = None
        self.first: int | None = None

    def __enter__(self) -> BatchProgress:
        if self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]} runs/s"),
                TextColumn("[red]{task.fields[failed]} failed"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self.bar.__enter__()
            self.task = self.bar.add_task(self.label, total=None, rate="-", failed=0)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)

    def __call__(self, done: int, total: int, failed: int) -> None:
        import time

        now = time.monotonic()
        if self.first is None:  # the first call tells how many runs a resumed batch had already
            self.first = done
        rate = (done - self.first) / max(now - self.t0, 1e-9)
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total, rate=f"{rate:.1f}", failed=failed)
            return
        if done == total or now - self.last_line >= 10.0:
            self.last_line = now
            eta = f"{(total - done) / rate:.0f} s" if rate > 0 and done < total else ("0 s" if done == total else "-")
            typer.echo(f"{self.label}: {done}/{total} runs, {failed} failed, {rate:.1f} runs/s, ETA {eta}", err=True)


def _parse_sets(items: list[str] | None) -> dict[str, Any]:
    """``dotted=value`` items as a nested mapping (values are YAML scalars)."""

    return apply_overrides({}, items or [], source="--set")


def _metric_choice(kinds: str | None, params: list[str] | None) -> Any:
    """``--metrics`` and ``--metric-param`` as the engine's metric choice."""
    if not params:
        return _policies(kinds) if kinds else None

    by_kind = _parse_sets(params)
    chosen = _policies(kinds) if kinds else default_registry().names("metric")
    for k in by_kind:
        if k not in chosen:
            default_registry().info("metric", k)  # an unknown kind suggests close ones
            raise UsvlabError(f"--metric-param {k}.*: metric {k!r} is not among --metrics {','.join(chosen)}")
    return {k: by_kind.get(k, {}) for k in chosen}


@app.command("batch")
@handle_errors
def batch_cmd(
    suites: Annotated[list[Path], typer.Argument(help="folders of scenario files, suite manifests, or scenario files")],
    out: Annotated[Path, typer.Option("--out", "-o", help="the result store (a folder)")],
    avoidance: VariantsOpt = DEFAULT_POLICY_LIST,
    executor: Annotated[
        str, typer.Option(help="where the runs are computed: local (default) or dask, or a plugin's")
    ] = FAMILY_DEFAULTS["executor"],
    address: Annotated[
        Optional[str], typer.Option(help="Dask scheduler address, e.g. tcp://host:8786 (default: a LocalCluster)")
    ] = None,
    workers: WorkersOpt = 0,
    resume: Annotated[
        bool, typer.Option(help="skip the runs already in the store with the same configuration; supersede changed ones")
    ] = False,
    overwrite: Annotated[bool, typer.Option(help="start an existing store again")] = False,
    keep_runs: Annotated[bool, typer.Option(help="keep each run's config, trajectory and metrics under runs/")] = False,
    figures: Annotated[bool, typer.Option(help="write each run's figures (keeps the runs)")] = False,
    metrics: Annotated[Optional[str], typer.Option(help="comma-separated metric plugins (default: every registered one)")] = None,
    metric_param: Annotated[
        Optional[list[str]], typer.Option(help="a metric's parameter: KIND.param=value, e.g. colregs.early_tcpa=20 (repeatable)")
    ] = None,
    set_: SetOpt = None,
    run_timeout: Annotated[
        float, typer.Option(min=0, help="wall-clock seconds one run may take before it is failed (0: no limit)")
    ] = DEFAULT_RUN_TIMEOUT,
) -> None:
    """Every scenario of the suites with every policy variant, into a result store (results.parquet)."""
    from . import api

    params: dict[str, Any] = {"address": address} if address else {}
    with BatchProgress("batch") as bar:
        res = api.batch(
            [str(s) for s in suites],
            out,
            policies=avoidance,
            executor=executor,
            executor_params=params,
            workers=_workers(workers),
            resume=resume,
            overwrite=overwrite,
            keep_runs=keep_runs,
            figures=figures,
            metrics=_metric_choice(metrics, metric_param),
            overrides=set_ or [],
            progress=bar,
            run_timeout=run_timeout,
        )
    if res.reconciled:
        typer.echo(f"resumed: {res.reconciled}")
    ran = len(res.outcomes) - res.skipped
    typer.echo(
        f"{ran} run(s) done, {res.skipped} already in the store, {len(res.failed)} failed; "
        f"{len(res.results)} row(s) in {out / 'results.parquet'}"
    )
    typer.echo(f"report: usvlab report {out}")
    _finish(res.outcomes, out)


@app.command()
@handle_errors
def generate(
    kind: Annotated[str, typer.Argument(help="generator plugin (colreg, random_encounters, or a plugin's)")],
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            "-o",
            help="folder to write the suite into, replaced whole: it must be new, empty or a suite usvlab generate wrote "
            "(every file starting with '# written by usvlab generate'), else give --overwrite",
        ),
    ],
    count: Annotated[int, typer.Option(min=1, help="number of scenarios (at most 1,000,000)")] = 10,
    seed: Annotated[int, typer.Option(min=0, max=MAX_SEED, help="seed: the same seed gives the same files")] = 0,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="replace --out even if it holds files usvlab generate did not write")
    ] = False,
    set_: SetOpt = None,
) -> None:
    """Write a suite of scenario files drawn by a generator plugin, each as it is drawn.

    The files go into a fresh folder that replaces --out whole once all are written. Each starts
    with a '# written by usvlab generate' line: a folder of such files is replaced without asking,
    any other non-empty folder only with --overwrite.
    """
    from . import api

    paths = api.generate(kind, out, count=count, seed=seed, params=_parse_sets(set_), overwrite=overwrite)
    typer.echo(f"wrote {len(paths)} scenario(s) to {out}")


def _latlon(text: str, option: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise UsvlabError(f"{option} {text!r}: expected LAT,LON in degrees, e.g. 63.44,10.38") from None
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise UsvlabError(f"{option} {text!r}: latitude within -90..90 and longitude within -180..180 degrees")
    return lat, lon


@app.command()
@handle_errors
def ais(
    file: Annotated[Path, typer.Argument(help="AIS recording: NMEA sentences with times, or a DMA / MarineCadastre CSV")],
    to_scenario: Annotated[
        bool, typer.Option("--to-scenario", help="cut a scenario from the recording (needs --origin, --out)")
    ] = False,
    origin: Annotated[Optional[str], typer.Option(help="the scenario's NED origin, LAT,LON (deg)")] = None,
    start: Annotated[
        Optional[str], typer.Option(help="the recording's time at t = 0, ISO 8601 (default: its first report)")
    ] = None,
    duration: Annotated[float, typer.Option(min=1.0, help="simulated time, s")] = 600.0,
    route: Annotated[
        Optional[list[str]], typer.Option(help="own ship's waypoint LAT,LON (repeat, in order; default: from the origin north)")
    ] = None,
    speed: Annotated[float, typer.Option(min=0.1, help="own ship's speed, m/s")] = 5.0,
    d_min: Annotated[
        Optional[float], typer.Option("--d-min", min=0.0, help="safe distance between centres, m (default 20; mind long hulls)")
    ] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="where to write the scenario (YAML)")] = None,
    force: Annotated[bool, typer.Option("--force", help="replace --out if it exists")] = False,
    kind: Annotated[Optional[str], typer.Option(help="the traffic model reading the recording (default ais_replay)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the summary as JSON")] = False,
) -> None:
    """Summarise an AIS recording (vessels, time span, area, message counts, rejects), or cut a scenario from it."""
    from . import api

    if not to_scenario:
        info = api.ais_summary(file, kind)
        if as_json:
            typer.echo(json.dumps(info, indent=2))
            return
        t, a = info["time"], info["area"]
        typer.echo(f"{file}: {info['layout']}, {info['reports']} position reports of {len(info['vessels'])} vessel(s)")
        typer.echo(f"  time {t['start']} to {t['end']} ({t['seconds']:g} s)")
        typer.echo(f"  area lat {a['lat_min']:.5f} to {a['lat_max']:.5f}, lon {a['lon_min']:.5f} to {a['lon_max']:.5f}")
        typer.echo("  messages " + ", ".join(f"type {k}: {v}" for k, v in sorted(info["messages"].items())))
        typer.echo("  rejected " + (", ".join(f"{k}: {v}" for k, v in sorted(info["rejects"].items())) or "none"))
        from tabulate import tabulate

        rows = [[v.get(k) for k in ("mmsi", "name", "length", "reports", "first", "last")] for v in info["vessels"]]
        typer.echo(tabulate(rows, headers=["mmsi", "name", "length [m]", "reports", "first", "last"], tablefmt="github"))
        return
    if origin is None or out is None:
        raise UsvlabError("--to-scenario needs --origin LAT,LON and --out FILE")
    waypoints = [_latlon(p, "--route") for p in route] if route else None
    if waypoints is not None and len(waypoints) < 2:
        raise UsvlabError("--route needs at least two waypoints (repeat --route LAT,LON)")
    sc = api.ais_scenario(
        file,
        out,
        origin=_latlon(origin, "--origin"),
        start=start,
        duration=duration,
        route=waypoints,
        speed=speed,
        d_min=d_min,
        kind=kind,
        force=force,
    )
    typer.echo(f"wrote {out}: {sc.name!r}, {sc.duration:g} s, {len(sc.obstacles)} replayed vessel(s)")


@app.command("metrics")
@handle_errors
def metrics_cmd(
    store: Annotated[Path, typer.Argument(help="a result store with kept runs (usvlab batch --keep-runs)")],
    metrics: Annotated[Optional[str], typer.Option(help="comma-separated metric plugins (default: every registered one)")] = None,
) -> None:
    """Recompute metric plugins on the kept runs of a store, without simulating again."""
    from . import api

    def skipped(folder: Path, reason: str) -> None:
        typer.echo(f"skipped {folder}: {reason}", err=True)

    frame = api.recompute_metrics(store, metrics=_policies(metrics) if metrics else None, on_skip=skipped)
    typer.echo(f"recomputed the metrics of {len(frame)} row(s) in {store / 'results.parquet'}")


@app.command()
@handle_errors
def report(
    store: Annotated[Path, typer.Argument(help="a result store (also while its batch runs)")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="where to write report.html and report.md")] = None,
    worst: Annotated[int, typer.Option(min=0, help="trajectories of this many worst runs (kept runs only)")] = 6,
    reference: Annotated[
        Optional[str], typer.Option(help="the variant the others are compared with (default: the batch's first)")
    ] = None,
) -> None:
    """Build report.html (self-contained) and report.md from a result store."""
    from ..study.report import build_report

    html, md = build_report(store, out or store, worst=worst, reference=reference)
    typer.echo(f"wrote {html} and {md}")


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM stops a command the way Ctrl-C does: cleanly, keeping what finished


def _generator_epilog() -> str:
    """The parameters of every registered generator, for ``usvlab generate --help``."""

    lines = ["Generators and their parameters (--set NAME=VALUE):", ""]
    for c in component_table(default_registry(), ["generator"])["generator"]:
        lines.append(f"{c['kind']}: {c['doc']}")
        lines += [f"  {p['name']} ({p['type']}, default {p['default']!r}): {p['description']}" for p in c["params"]]
        lines.append("")
    return "\n\n".join(lines)


def main() -> None:
    """Console-script entry point."""
    import signal
    import sys

    signal.signal(signal.SIGTERM, _terminate)
    if sys.argv[1:2] == ["generate"] and ("--help" in sys.argv or "-h" in sys.argv):
        for command in app.registered_commands:
            if command.callback is not None and command.callback.__name__ == "generate":
                command.epilog = _generator_epilog()
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
