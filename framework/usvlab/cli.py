"""The ``usvlab`` command line (typer).  Every command goes through the Python API."""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path
from typing import Annotated, Any, Callable, Optional

import typer

from .components import FAMILIES
from .errors import ConfigError, SimulationError, UsvlabError

app = typer.Typer(
    name="usvlab",
    help="usvlab: compose, validate and run USV collision-avoidance scenarios.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

SetOpt = Annotated[Optional[list[str]], typer.Option("--set", "-s", help="override a field: dotted.path=value (repeatable)")]
KindOpt = Annotated[Optional[str], typer.Option(help="component name (shortcut for components.<family>.kind)")]
JobsOpt = Annotated[int, typer.Option(help="parallel runs (0: one process per core, at most 4)")]
PoliciesOpt = Annotated[str, typer.Option(help="comma-separated avoidance policies")]


def _fail(message: str, code: int) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def handle_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn usvlab errors into a message on stderr and a non-zero exit code (no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except ConfigError as exc:
            _fail(str(exc), 2)
        except SimulationError as exc:
            _fail(str(exc), 3)
        except UsvlabError as exc:
            _fail(str(exc), 2)
        except OSError as exc:  # unwritable output folder, a file where a folder should be, full disk
            where = f" ({exc.filename})" if exc.filename else ""
            _fail(f"cannot write the outputs: {exc.strerror or exc}{where}", 4)

    return wrapper


def _kind_overrides(base: dict[str, Any], **kinds: Optional[str]) -> list[str]:
    """``--avoidance vo`` and friends as overrides; params are reset when the kind changes."""
    out = []
    comps = base.get("components") or {}
    for family, kind in kinds.items():
        if kind is None:
            continue
        out.append(f"components.{family}.kind={kind}")
        if (comps.get(family) or {}).get("kind") != kind:
            out.append(f"components.{family}.params={{}}")
    return out


def _load(path: Path, overrides: list[str], **kinds: Optional[str]):
    from .config import apply_overrides, read_config_file, resolve_scenario

    data = read_config_file(path)
    data = apply_overrides(data, _kind_overrides(data, **kinds) + list(overrides))
    return resolve_scenario(data, source=str(path))


@app.command()
@handle_errors
def run(
    scenario: Annotated[Path, typer.Argument(help="scenario file (YAML or TOML)")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/<name>)")] = None,
    set_: SetOpt = None,
    plant: KindOpt = None,
    traffic: KindOpt = None,
    guidance: KindOpt = None,
    avoidance: KindOpt = None,
    controller: KindOpt = None,
    figures: Annotated[bool, typer.Option(help="write the PNG figures")] = True,
) -> None:
    """Run one scenario and write config.yaml, trajectory.parquet, metrics.json and figures."""
    from .api import run as run_api

    sc = _load(scenario, set_ or [], plant=plant, traffic=traffic, guidance=guidance, avoidance=avoidance, controller=controller)
    result = run_api(sc)
    out = out or Path("runs") / sc.name
    result.save(out, figures=figures)
    m = result.metrics
    dmin = "n/a" if m.min_distance is None else f"{m.min_distance:.2f} m"
    typer.echo(
        f"{sc.name} [{m.avoidance}]: min distance {dmin} (d_min {m.d_min:g} m), "
        f"safety {'VIOLATED' if m.safety_violated else 'kept'}, collided {m.collided}, "
        f"goal {'reached at %.1f s' % m.time_to_goal if m.reached_goal else 'not reached'}, "
        f"{m.sim_time:.1f} s simulated in {m.wall_time:.2f} s -> {out}"
    )


@app.command()
@handle_errors
def validate(
    scenario: Annotated[Path, typer.Argument(help="scenario file (YAML or TOML)")],
    set_: SetOpt = None,
    show: Annotated[bool, typer.Option(help="print the resolved config")] = False,
) -> None:
    """Check a scenario file; print what it resolves to."""
    sc = _load(scenario, set_ or [])
    c = sc.components
    typer.echo(
        f"{scenario}: valid scenario {sc.name!r}: {sc.duration:g} s at dt {sc.dt:g} s, "
        f"{len(sc.obstacles)} obstacle(s); plant={c.plant.kind} traffic={c.traffic.kind} "
        f"guidance={c.guidance.kind} avoidance={c.avoidance.kind} controller={c.controller.kind}"
    )
    if show:
        typer.echo(sc.to_yaml())


@app.command()
@handle_errors
def compose(
    output: Annotated[Path, typer.Option("--output", "-o", help="where to write the composed YAML")],
    from_: Annotated[Optional[Path], typer.Option("--from", help="start from this scenario file")] = None,
    template: Annotated[Optional[str], typer.Option(help="start from a bundled template (see 'usvlab templates')")] = None,
    name: Annotated[Optional[str], typer.Option(help="scenario name")] = None,
    set_: SetOpt = None,
    plant: KindOpt = None,
    traffic: KindOpt = None,
    guidance: KindOpt = None,
    avoidance: KindOpt = None,
    controller: KindOpt = None,
) -> None:
    """Mix components into a complete scenario and write it with every default spelled out."""
    from .config import apply_overrides, dump_scenario, read_config_file, resolve_scenario
    from .templates import template_path

    if from_ is not None and template is not None:
        raise UsvlabError("give either --from or --template, not both")
    base = from_ if from_ is not None else template_path(template or "paper/head_on")
    data = read_config_file(base)
    extra = [f"name={name}"] if name else []
    data = apply_overrides(
        data,
        _kind_overrides(data, plant=plant, traffic=traffic, guidance=guidance, avoidance=avoidance, controller=controller)
        + extra
        + list(set_ or []),
    )
    sc = resolve_scenario(data, source=f"{base} with overrides")
    dump_scenario(sc, output)
    c = sc.components
    typer.echo(
        f"wrote {output}: {sc.name!r} with plant={c.plant.kind} traffic={c.traffic.kind} guidance={c.guidance.kind} "
        f"avoidance={c.avoidance.kind} controller={c.controller.kind}"
    )


@app.command()
@handle_errors
def templates() -> None:
    """List the bundled scenario templates."""
    from .templates import list_templates

    for name, path in list_templates().items():
        typer.echo(f"{name:28s} {path}")


def _policies(text: str) -> list[str]:
    out = [p.strip() for p in text.split(",") if p.strip()]
    if not out:
        raise UsvlabError("--avoidance needs at least one policy name")
    from .registry import default_registry

    reg = default_registry()
    for p in out:
        reg.info("avoidance", p)  # unknown names fail here, with suggestions
    return out


def _print_outcomes(outcomes, frame, out: Path) -> None:
    from .batch import markdown_table

    typer.echo(markdown_table(frame))
    for o in outcomes:
        if not o.ok:
            typer.echo(f"warning: {o.scenario} [{o.avoidance}] failed: {o.error} (see {o.out_dir / 'error.txt'})", err=True)
    typer.echo(f"outputs in {out}")


@app.command("compare")
@handle_errors
def compare_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario file")],
    avoidance: PoliciesOpt = "pvo,vo,sbg_srf",
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/compare/<name>)")] = None,
    set_: SetOpt = None,
    jobs: JobsOpt = 0,
    figures: Annotated[bool, typer.Option(help="write the PNG figures")] = True,
) -> None:
    """Run several avoidance policies on one scenario: each run's outputs, a metrics table and overlaid figures."""
    from .batch import compare, default_jobs

    sc = _load(scenario, set_ or [])
    out = out or Path("runs") / "compare" / sc.name
    outcomes, frame = compare(sc, _policies(avoidance), out, jobs=jobs or default_jobs(), figures=figures)
    _print_outcomes(outcomes, frame, out)


@app.command("sweep")
@handle_errors
def sweep_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario file")],
    vary: Annotated[list[str], typer.Option(help="dotted.path=v1,v2,... (repeatable; Cartesian product)")],
    avoidance: PoliciesOpt = "pvo,vo",
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/sweep/<name>)")] = None,
    set_: SetOpt = None,
    jobs: JobsOpt = 0,
    figures: Annotated[bool, typer.Option(help="write every run's PNG figures")] = False,
) -> None:
    """Parameter study: every combination of the --vary values with every policy, one table."""
    from .batch import default_jobs, parse_vary, sweep

    sc = _load(scenario, set_ or [])
    out = out or Path("runs") / "sweep" / sc.name
    outcomes, _ = sweep(sc, _policies(avoidance), parse_vary(vary), out, jobs=jobs or default_jobs(), figures=figures)
    typer.echo((out / "sweep.md").read_text())
    for o in outcomes:
        if not o.ok:
            typer.echo(f"warning: {o.out_dir.parent.name} [{o.avoidance}] failed: {o.error}", err=True)
    typer.echo(f"outputs in {out}")


PAPER_ORDER = ("head_on", "overtaking", "crossing", "multi_vessel")
READINGS = {"ned": "paper", "enu": "paper_enu"}


@app.command()
@handle_errors
def paper(
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/paper"),
    avoidance: PoliciesOpt = "pvo,vo,sbg_srf",
    reading: Annotated[str, typer.Option(help="frame reading of the paper's tables: ned (CONVENTIONS), enu, or both")] = "both",
    jobs: JobsOpt = 0,
    figures: Annotated[bool, typer.Option(help="write the PNG figures")] = True,
) -> None:
    """Reproduce the paper: its four scenarios (Tables 3-4) with every policy, figures and one summary table."""
    import pandas as pd

    from .batch import compare, default_jobs, write_tables
    from .config import load_scenario
    from .templates import template_path

    if reading not in (*READINGS, "both"):
        raise UsvlabError(f"--reading must be one of ned, enu, both (got {reading!r})")
    folders = list(READINGS.values()) if reading == "both" else [READINGS[reading]]
    policies = _policies(avoidance)
    frames, all_outcomes = [], []
    for folder in folders:
        for name in PAPER_ORDER:
            sc = load_scenario(template_path(f"{folder}/{name}"))
            outcomes, frame = compare(sc, policies, out / sc.name, jobs=jobs or default_jobs(), figures=figures)
            frames.append(frame)
            all_outcomes += outcomes
    frame = pd.concat(frames, ignore_index=True)
    write_tables(frame, out, "summary")
    _print_outcomes(all_outcomes, frame, out)


@app.command()
@handle_errors
def montecarlo(
    spec: Annotated[Path, typer.Argument(help="Monte-Carlo spec file (see scenarios/montecarlo/)")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="output folder (default: runs/montecarlo/<name>)")] = None,
    runs: Annotated[Optional[int], typer.Option(help="override the number of samples")] = None,
    set_: SetOpt = None,
    jobs: JobsOpt = 0,
    figures: Annotated[bool, typer.Option(help="write every run's PNG figures (slow)")] = False,
) -> None:
    """Random encounters: every sample with every policy, rates with confidence intervals, paired comparison."""
    from rich.progress import Progress

    from .batch import default_jobs
    from .montecarlo import load_spec, run_batch

    sp = load_spec(spec, ([f"runs={runs}"] if runs else []) + list(set_ or []))
    out = out or Path("runs") / "montecarlo" / sp.name
    with Progress(transient=True) as bar:
        task = bar.add_task(f"{sp.name}: {sp.runs} samples x {len(sp.policies)} policies", total=sp.runs * len(sp.policies))
        outcomes, _ = run_batch(sp, out, jobs=jobs or default_jobs(), figures=figures, relative_to=spec.parent,
                                progress=lambda done, total: bar.update(task, completed=done))
    typer.echo((out / "summary.md").read_text())
    failed = [o for o in outcomes if not o.ok]
    if failed:
        typer.echo(f"warning: {len(failed)} run(s) failed; reasons in {out / 'summary.md'} and each error.txt", err=True)
    typer.echo(f"outputs in {out}")


@app.command()
@handle_errors
def bench(
    quick: Annotated[bool, typer.Option(help="short measurement (for smoke tests)")] = False,
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="also write the JSON here")] = None,
) -> None:
    """Measure the hot paths and print the figures as JSON (see usvlab.bench)."""
    from .bench import run_benchmarks
    from .io import atomic_write_json

    figures = run_benchmarks(quick=quick)
    text = json.dumps(figures, indent=2)
    typer.echo(text)
    if output is not None:
        atomic_write_json(output, figures)


def _param_rows(cls: type) -> list[dict[str, Any]]:
    rows = []
    for fname, f in cls.Params.model_fields.items():
        ann = f.annotation
        tname = ann.__name__ if isinstance(ann, type) else str(ann).replace("typing.", "")
        default = f.get_default(call_default_factory=True)
        rows.append({"name": fname, "type": tname, "default": default, "description": f.description or ""})
    return rows


@app.command()
@handle_errors
def plugins(
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    family: Annotated[Optional[str], typer.Option(help="only this family")] = None,
) -> None:
    """Every registered component by family: package, version and parameters."""
    from .registry import default_registry

    reg = default_registry()
    families = [family] if family else list(FAMILIES)
    for f in families:
        if f not in FAMILIES:
            raise UsvlabError(f"unknown family {f!r}; families: {', '.join(FAMILIES)}")
    data = {
        f: [
            {
                "name": info.name,
                "class": f"{info.cls.__module__}.{info.cls.__qualname__}",
                "plugin": info.plugin,
                "package": info.package,
                "version": info.version,
                "doc": (info.cls.__doc__ or "").strip().splitlines()[0] if info.cls.__doc__ else "",
                "params": _param_rows(info.cls),
                "schema": info.params_schema,
            }
            for info in (reg.info(f, n) for n in reg.names(f))
        ]
        for f in families
    }
    failed = [{"entry_point": x.entry_point, "package": x.package, "error": x.error} for x in reg.failed]
    if as_json:
        typer.echo(json.dumps({"components": data, "failed_plugins": failed}, indent=2, default=str))
        return
    for f, comps in data.items():
        typer.echo(f"{f}:")
        for c in comps:
            typer.echo(f"  {c['name']}  ({c['package']} {c['version']}, plugin {c['plugin']!r})  {c['doc']}")
            for p in c["params"]:
                typer.echo(f"      {p['name']}: {p['type']} = {p['default']!r}  {p['description']}")
    for x in failed:
        typer.echo(f"failed plugin {x['entry_point']!r} from {x['package']}: {x['error']}", err=True)


@app.command()
@handle_errors
def check(
    components: Annotated[Optional[list[str]], typer.Argument(help="FAMILY/NAME items (default: every registered component)")] = None,
) -> None:
    """Run the conformance checks on registered components (exit code 1 if any fails)."""
    from .conformance import check_component
    from .registry import default_registry

    reg = default_registry()
    items = []
    for item in components or [f"{f}/{n}" for f in FAMILIES for n in reg.names(f)]:
        if "/" not in item:
            raise UsvlabError(f"expected FAMILY/NAME (e.g. avoidance/pvo), got {item!r}")
        items.append(tuple(item.split("/", 1)))
    failed = 0
    for family, name in items:
        problems = check_component(reg, family, name)
        info = reg.info(family, name)
        typer.echo(f"{'ok  ' if not problems else 'FAIL'} {family}/{name} ({info.package} {info.version})")
        for p in problems:
            typer.echo(f"       - {p}")
        failed += bool(problems)
    if failed:
        typer.echo(f"{failed} component(s) failed the conformance checks", err=True)
        raise typer.Exit(1)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
