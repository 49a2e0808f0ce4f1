"""Nothing written or deleted outside the folder the user chose.

Planted symbolic links inside an output folder are never followed, ``generate`` replaces only a
folder it wrote, generator output is bounded and streamed, names from plugins are checked before
they become paths, atomic writes replace only regular files, and a lock file does not outlive its
command.  Every command runs as the real console script, in a subprocess.
"""

from __future__ import annotations

import itertools
import os
import shutil
import stat
import subprocess
import textwrap
import time
from pathlib import Path

import pytest

from usvlab.contract.errors import UsvlabError
from usvlab.contract.storage import LOCK_NAME, MAX_NAME_BYTES, atomic_write_text, check_no_links, child_path, folder_lock
from usvlab.study.suite import GENERATED_MARK, MAX_SCENARIOS, bound_generator, generated

ROOT = Path(__file__).resolve().parents[1]
CROSSING = ROOT / "scenarios" / "examples" / "crossing.yaml"

#: A third-party plugin: generators that misbehave (or watch how they are consumed).
PLUGIN = textwrap.dedent(
    '''
    """Generators of tests/test_file_safety.py."""

    import os
    from pathlib import Path

    from usvlab import ComponentParams, hookimpl
    from usvlab.contract.extensions import ScenarioGenerator


    def _base(registry):
        from usvlab.sim.config import load_scenario
        from usvlab.sim.templates import template_path

        return load_scenario(template_path("paper/head_on"), registry=registry)


    class Hostile(ScenarioGenerator):
        """Names its last scenario $HOSTILE_NAME (``<NUL>`` stands for a NUL character)."""

        kind = "hostile"

        class Params(ComponentParams):
            pass

        def generate(self, count, seed, registry):
            base, out = _base(registry), []
            for i in range(count):
                sc = base.model_copy()
                sc.name = os.environ["HOSTILE_NAME"].replace("<NUL>", "\\0") if i == count - 1 else f"ok_{i}"
                out.append(sc)
            return out


    class Watched(ScenarioGenerator):
        """Fails unless every scenario yielded so far is on disk before the next one is drawn."""

        kind = "watched"

        class Params(ComponentParams):
            pass

        def generate(self, count, seed, registry):
            raise AssertionError("generate must not be called: usvlab reads iter_scenarios")

        def iter_scenarios(self, count, seed, registry):
            base = _base(registry)
            where = Path(os.environ["WATCH_DIR"])
            for i in range(count):
                written = len(list(where.glob(".*.tmp/*.yaml")))
                if written != i:
                    raise SystemExit(f"not streamed: {written} file(s) on disk before scenario {i}")
                yield base.with_changes({"name": f"watched_{i}"}, registry=registry)


    class ListOnly(ScenarioGenerator):
        """A third-party generator of the list contract only (no iter_scenarios)."""

        kind = "list_only"

        class Params(ComponentParams):
            pass

        def generate(self, count, seed, registry):
            base = _base(registry)
            return [base.with_changes({"name": f"listed_{i}"}, registry=registry) for i in range(count)]


    @hookimpl
    def usvlab_register_generators(register):
        register(Hostile)
        register(Watched)
        register(ListOnly)
    '''
)


@pytest.fixture
def work(tmp_path):
    """``tmp_path/w/work``: outputs go here, so a path escaping it by one or two levels stays in tmp_path."""
    work = tmp_path / "w" / "work"
    work.mkdir(parents=True)
    shutil.copy(CROSSING, work / "base.yaml")
    return work


@pytest.fixture
def plugin_env(tmp_path):
    """An environment that loads the generators of :data:`PLUGIN` (module ``fs_safety_plugin``)."""
    folder = tmp_path / "plugin"
    folder.mkdir()
    (folder / "fs_safety_plugin.py").write_text(PLUGIN)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(folder), *filter(None, [env.get("PYTHONPATH")])])
    env["USVLAB_PLUGINS"] = "fs_safety_plugin"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def cli(usvlab_cmd, cwd, *args, env=None, timeout=300):
    return subprocess.run([*usvlab_cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)


def assert_clear_error(p, *needles, code=2):
    assert p.returncode == code, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout
    for n in needles:
        assert n in p.stderr, p.stderr


def tree(root: Path) -> dict[str, str]:
    """Every path under ``root`` (links not followed): a link's target, a file's bytes, a folder's kind."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = "link -> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "dir"
            elif p.is_fifo():
                out[rel] = "fifo"
            else:
                out[rel] = p.read_bytes().decode("utf-8", "replace")
    return out


def victim(where: Path) -> Path:
    """A folder of someone else's: a file and a ``.git`` folder."""
    where.mkdir(parents=True)
    (where / "notes.txt").write_text("mine\n")
    (where / ".git").mkdir()
    (where / ".git" / "config").write_text("[core]\n")
    return where


def short_suite(usvlab_cmd, out: Path, count: int = 2) -> None:
    p = cli(
        usvlab_cmd, out.parent, "generate", "colreg", "--count", count, "--out", out,
        "--set", "route_length=300", "--set", "tcpa=[20,30]",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr


# --- 1. links inside an output folder ---------------------------------------------------------


def test_a_planted_runs_link_in_a_store_is_not_followed(usvlab_cmd, work, tmp_path):
    short_suite(usvlab_cmd, work / "suite")
    other = victim(tmp_path / "other")
    before = tree(other)
    (work / "store").mkdir()
    (work / "store" / "runs").symlink_to(other)
    p = cli(usvlab_cmd, work, "batch", "suite", "--out", "store", "--avoidance", "none", "--keep-runs", "--workers", "2")
    assert p.returncode in (2, 5), p.stdout + p.stderr  # refused, or every run failed saying why
    assert "Traceback" not in p.stderr
    assert "store/runs is a symbolic link inside the output folder" in p.stderr + p.stdout
    assert tree(other) == before
    assert (work / "store" / "runs").is_symlink() and os.readlink(work / "store" / "runs") == str(other)


def test_a_planted_run_folder_link_is_not_replaced(usvlab_cmd, work, tmp_path):
    other = victim(tmp_path / "other")
    before = tree(other)
    (work / "out").mkdir()
    (work / "out" / "none").symlink_to(other)
    p = cli(usvlab_cmd, work, "compare", "base.yaml", "--avoidance", "none", "--out", "out", "--no-figures")
    assert p.returncode in (2, 5) and "out/none is a symbolic link" in p.stderr + p.stdout, p.stdout + p.stderr
    assert tree(other) == before
    assert (work / "out" / "none").is_symlink()


def test_a_planted_file_link_in_an_output_folder_is_not_written_through(usvlab_cmd, work, tmp_path):
    (tmp_path / "precious.csv").write_text("a,b\n1,2\n")
    (work / "out").mkdir()
    (work / "out" / "metrics.csv").symlink_to(tmp_path / "precious.csv")
    p = cli(usvlab_cmd, work, "compare", "base.yaml", "--avoidance", "none", "--out", "out", "--no-figures")
    assert_clear_error(p, "metrics.csv is a symbolic link inside the output folder")
    assert (tmp_path / "precious.csv").read_text() == "a,b\n1,2\n"
    assert (work / "out" / "metrics.csv").is_symlink()


@pytest.mark.parametrize("dangling", [False, True])
def test_a_lock_file_that_is_a_link_is_refused(usvlab_cmd, work, tmp_path, dangling):
    target = tmp_path / "elsewhere.lock"
    if not dangling:
        target.write_text("someone's file\n")
    (work / "out").mkdir()
    (work / "out" / LOCK_NAME).symlink_to(target)
    p = cli(usvlab_cmd, work, "run", "base.yaml", "--out", "out", "--no-figures")
    assert_clear_error(p, LOCK_NAME, "symbolic link")
    assert (work / "out" / LOCK_NAME).is_symlink()
    if dangling:
        assert not os.path.lexists(target)  # not created through the link
    else:
        assert target.read_text() == "someone's file\n"
    assert sorted(p.name for p in (work / "out").iterdir()) == [LOCK_NAME]


def test_a_lock_file_that_is_not_a_regular_file_is_refused(usvlab_cmd, work):
    (work / "out").mkdir()
    os.mkfifo(work / "out" / LOCK_NAME)
    p = cli(usvlab_cmd, work, "run", "base.yaml", "--out", "out", "--no-figures", timeout=60)
    assert_clear_error(p, LOCK_NAME, "named pipe")
    assert stat.S_ISFIFO(os.lstat(work / "out" / LOCK_NAME).st_mode)


def test_links_below_the_root_are_refused_and_the_users_own_links_followed(tmp_path):
    other = victim(tmp_path / "other")
    root = tmp_path / "root"
    root.mkdir()
    (root / "runs").symlink_to(other)
    with pytest.raises(UsvlabError, match="runs is a symbolic link inside the output folder"):
        check_no_links(root / "runs" / "a" / "b", root)
    with pytest.raises(UsvlabError, match="runs is a symbolic link inside the output folder"):
        atomic_write_text(root / "runs" / "x.txt", "x", root=root)
    with pytest.raises(UsvlabError, match="not inside"):
        check_no_links(tmp_path / "elsewhere", root)
    with pytest.raises(UsvlabError, match="symbolic link"):  # without a root: the target and its parent
        check_no_links(root / "runs" / "x")
    assert tree(other) == {"notes.txt": "mine\n", ".git": "dir", ".git/config": "[core]\n"}
    chosen = tmp_path / "chosen"
    chosen.symlink_to(other)  # a link the user typed is the user's: followed
    atomic_write_text(chosen / "new.txt", "x", root=chosen)
    assert (other / "new.txt").read_text() == "x"


# --- 2. generate replaces only a folder it wrote -----------------------------------------------


def test_generate_refuses_a_folder_it_did_not_write(usvlab_cmd, work):
    repo = victim(work / "repo")
    before = tree(repo)
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "2", "--out", "repo")
    assert_clear_error(p, "repo holds files usvlab generate did not write", "--overwrite")
    assert tree(repo) == before
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "2", "--out", "repo", "--overwrite")
    assert p.returncode == 0, p.stderr
    assert len(list(repo.iterdir())) == 2 and all(f.suffix == ".yaml" for f in repo.iterdir())


def test_generate_replaces_its_own_suite_and_an_empty_folder(usvlab_cmd, work):
    (work / "empty").mkdir()
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "3", "--out", "empty")
    assert p.returncode == 0, p.stderr
    files = sorted((work / "empty").iterdir())
    assert len(files) == 3 and all(f.read_text().startswith(GENERATED_MARK) for f in files)
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "1", "--seed", "4", "--out", "empty")
    assert p.returncode == 0, p.stderr  # its own suite: replaced without --overwrite
    assert len(list((work / "empty").iterdir())) == 1
    (work / "empty" / "README.md").write_text("my notes\n")  # now it holds something of the user's
    before = tree(work / "empty")
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "1", "--out", "empty")
    assert_clear_error(p, "'README.md'", "--overwrite")
    assert tree(work / "empty") == before


def test_generate_refuses_a_file_and_a_link_to_someone_elses_folder(usvlab_cmd, work, tmp_path):
    (work / "file.txt").write_text("keep\n")
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "1", "--out", "file.txt", "--overwrite")
    assert_clear_error(p, "file.txt", "not a folder")
    assert (work / "file.txt").read_text() == "keep\n"
    other = victim(tmp_path / "other")
    before = tree(other)
    (work / "link").symlink_to(other)
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", "1", "--out", "link")
    assert_clear_error(p, "did not write", "--overwrite")
    assert tree(other) == before and (work / "link").is_symlink()


# --- 3. bounded, streamed generation ----------------------------------------------------------


def test_generate_count_is_bounded(usvlab_cmd, work):
    t0 = time.monotonic()
    p = cli(usvlab_cmd, work, "generate", "colreg", "--count", str(10**12), "--out", "big", timeout=60)
    assert_clear_error(p, f"1 to {MAX_SCENARIOS:,} scenarios")
    assert time.monotonic() - t0 < 30 and not (work / "big").exists()
    (work / "m.yaml").write_text(f"name: m\nitems:\n  - generate: colreg\n    count: {10**12}\n")
    p = cli(usvlab_cmd, work, "batch", "m.yaml", "--out", "store", "--avoidance", "none", timeout=60)
    assert_clear_error(p, "m.yaml", "count", f"{MAX_SCENARIOS}")
    assert not (work / "store" / "runs").exists()


def test_generate_writes_each_scenario_as_it_is_drawn(usvlab_cmd, work, plugin_env):
    env = {**plugin_env, "WATCH_DIR": str(work)}
    p = cli(usvlab_cmd, work, "generate", "watched", "--count", "5", "--out", "out", env=env)
    assert p.returncode == 0, p.stdout + p.stderr
    assert sorted(f.name for f in (work / "out").iterdir()) == [f"watched_{i}.yaml" for i in range(5)]


def test_a_generator_of_the_list_contract_still_works(usvlab_cmd, work, plugin_env):
    p = cli(usvlab_cmd, work, "generate", "list_only", "--count", "3", "--out", "out", env=plugin_env)
    assert p.returncode == 0, p.stdout + p.stderr
    assert sorted(f.name for f in (work / "out").iterdir()) == [f"listed_{i}.yaml" for i in range(3)]


@pytest.mark.parametrize("kind", ["colreg", "random_encounters"])
def test_the_built_in_generators_draw_one_scenario_at_a_time(shared_registry, kind):
    gen = bound_generator(shared_registry, kind, {})
    t0 = time.monotonic()
    first = list(itertools.islice(gen.iter_scenarios(MAX_SCENARIOS, 3, shared_registry), 2))
    assert time.monotonic() - t0 < 30  # two drawn, not a million
    assert [s.model_dump() for s in first] == [s.model_dump() for s in gen.generate(2, 3, shared_registry)]
    it = generated(kind, MAX_SCENARIOS, 3, {}, shared_registry)  # lazy: returns at once
    assert next(it).model_dump() == first[0].model_dump()


# --- 4. names from plugins ----------------------------------------------------------------------

HOSTILE = ["../../escaped", "..", "a/b", "", ".hidden", "x" * (MAX_NAME_BYTES + 1), "nul<NUL>byte", "back\\slash"]


@pytest.mark.parametrize("name", [*HOSTILE, "ABS"])
def test_a_generators_scenario_names_never_become_paths_outside_out(usvlab_cmd, work, tmp_path, plugin_env, name):
    if name == "ABS":
        name = str(tmp_path / "abs_escaped")
    short_suite(usvlab_cmd, work / "out")  # a suite already there stays as it was
    before = tree(tmp_path)
    env = {**plugin_env, "HOSTILE_NAME": name}
    p = cli(usvlab_cmd, work, "generate", "hostile", "--count", "2", "--out", "out", env=env)
    assert_clear_error(p, "generator 'hostile' returned a scenario named", "cannot be a file or folder name")
    assert tree(tmp_path) == before


def test_duplicate_names_are_refused_as_they_stream(usvlab_cmd, work, tmp_path, plugin_env):
    before = tree(tmp_path)
    env = {**plugin_env, "HOSTILE_NAME": "ok_0"}
    p = cli(usvlab_cmd, work, "generate", "hostile", "--count", "3", "--out", "out", env=env)
    assert_clear_error(p, "two scenarios named 'ok_0'")
    assert tree(tmp_path) == before


def test_a_manifests_generator_names_are_checked_too(usvlab_cmd, work, tmp_path, plugin_env):
    (work / "m.yaml").write_text("name: m\nitems:\n  - generate: hostile\n    count: 2\n")
    before = tree(tmp_path)
    env = {**plugin_env, "HOSTILE_NAME": "../../escaped"}
    p = cli(usvlab_cmd, work, "batch", "m.yaml", "--out", "store", "--avoidance", "none", "--keep-runs", env=env)
    assert_clear_error(p, "cannot be a file or folder name")
    after = tree(tmp_path)
    assert {k: v for k, v in after.items() if not k.startswith("w/work/store")} == before
    assert not (work / "store" / "runs").exists()


@pytest.mark.parametrize("name", [*HOSTILE, "/abs", "tab\there", "line\nbreak", "\ud800"])
def test_child_path_refuses_what_is_not_one_plain_name(tmp_path, name):
    with pytest.raises(UsvlabError, match="cannot be a file or folder name"):
        child_path(tmp_path, "runs", name.replace("<NUL>", "\0"))


def test_child_path_joins_plain_names_and_stays_under_the_root(tmp_path):
    assert child_path(tmp_path, "runs", "head_on", "pvo_d=30") == tmp_path / "runs" / "head_on" / "pvo_d=30"
    assert child_path(tmp_path, "a" * MAX_NAME_BYTES) == tmp_path / ("a" * MAX_NAME_BYTES)
    (tmp_path / "runs").symlink_to(tmp_path / "w")
    with pytest.raises(UsvlabError, match="symbolic link"):
        child_path(tmp_path, "runs", "x")


# --- 5. atomic writes only over regular files -----------------------------------------------------


def test_compose_never_replaces_a_fifo_or_a_folder(usvlab_cmd, work):
    os.mkfifo(work / "pipe")
    for extra in ([], ["--force"]):
        p = cli(usvlab_cmd, work, "compose", "-o", "pipe", *extra, timeout=60)
        assert_clear_error(p, "pipe", "named pipe (FIFO), not a regular file")
        assert stat.S_ISFIFO(os.lstat(work / "pipe").st_mode)
    (work / "dir").mkdir()
    (work / "dir" / "kept.txt").write_text("kept\n")
    p = cli(usvlab_cmd, work, "compose", "-o", "dir", "--force")
    assert_clear_error(p, "dir is a folder, not a regular file")
    assert tree(work / "dir") == {"kept.txt": "kept\n"}
    (work / "to_pipe").symlink_to(work / "pipe")
    p = cli(usvlab_cmd, work, "compose", "-o", "to_pipe", "--force", timeout=60)
    assert_clear_error(p, "named pipe")
    assert (work / "to_pipe").is_symlink() and stat.S_ISFIFO(os.lstat(work / "pipe").st_mode)


def test_compose_replaces_an_existing_file_only_with_force(usvlab_cmd, work):
    (work / "mine.yaml").write_text("my own scenario\n")
    p = cli(usvlab_cmd, work, "compose", "-o", "mine.yaml")
    assert_clear_error(p, "mine.yaml exists", "--force")
    assert (work / "mine.yaml").read_text() == "my own scenario\n"
    p = cli(usvlab_cmd, work, "compose", "-o", "mine.yaml", "--force")
    assert p.returncode == 0, p.stderr
    assert "name: head_on" in (work / "mine.yaml").read_text()
    p = cli(usvlab_cmd, work, "compose", "-o", "new.yaml")  # a new file needs no --force
    assert p.returncode == 0, p.stderr


def test_compose_writes_through_a_symlink(usvlab_cmd, work, tmp_path):
    real = tmp_path / "elsewhere" / "real.yaml"
    real.parent.mkdir()
    real.write_text("old\n")
    (work / "link.yaml").symlink_to(real)
    p = cli(usvlab_cmd, work, "compose", "-o", "link.yaml")
    assert_clear_error(p, "real.yaml exists", "--force")
    assert real.read_text() == "old\n"
    p = cli(usvlab_cmd, work, "compose", "-o", "link.yaml", "--force")
    assert p.returncode == 0, p.stderr
    assert (work / "link.yaml").is_symlink() and os.readlink(work / "link.yaml") == str(real)
    assert "name: head_on" in real.read_text()
    assert sorted(p.name for p in real.parent.iterdir()) == ["real.yaml"]  # no temporary file left
    assert sorted(p.name for p in work.iterdir()) == ["base.yaml", "link.yaml"]


def test_every_writer_refuses_a_non_regular_target(usvlab_cmd, work):
    short_suite(usvlab_cmd, work / "suite", count=1)
    p = cli(usvlab_cmd, work, "batch", "suite", "--out", "store", "--avoidance", "none")
    assert p.returncode == 0, p.stderr
    os.mkfifo(work / "report.md")
    p = cli(usvlab_cmd, work, "report", "store", "--out", ".", timeout=120)
    assert_clear_error(p, "report.md is a named pipe")
    assert stat.S_ISFIFO(os.lstat(work / "report.md").st_mode)


# --- 6. no lock file left behind ----------------------------------------------------------------


def test_no_lock_file_is_left_in_a_store_or_an_output_folder(usvlab_cmd, work):
    short_suite(usvlab_cmd, work / "suite", count=1)
    p = cli(usvlab_cmd, work, "batch", "suite", "--out", "store", "--avoidance", "none", "--keep-runs")
    assert p.returncode == 0, p.stderr
    assert (work / "store" / "results.parquet").exists() and not os.path.lexists(work / "store" / LOCK_NAME)
    p = cli(usvlab_cmd, work, "compare", "base.yaml", "--avoidance", "none", "--out", "cmp", "--no-figures")
    assert p.returncode == 0, p.stderr
    assert (work / "cmp" / "metrics.csv").exists() and not os.path.lexists(work / "cmp" / LOCK_NAME)
    p = cli(usvlab_cmd, work, "run", "base.yaml", "--out", "bad", "--set", "dt=-1")  # fails before it runs
    assert p.returncode == 2
    assert not os.path.lexists(work / "bad" / LOCK_NAME)


def test_the_lock_file_is_removed_only_if_it_is_still_the_one_locked(tmp_path):
    with folder_lock(tmp_path):
        lock = tmp_path / LOCK_NAME
        assert lock.is_file()
        lock.unlink()
        lock.write_text("another process's lock\n")  # a new file (another inode) at the same path
    assert lock.read_text() == "another process's lock\n"
    lock.unlink()
    with folder_lock(tmp_path):
        pass
    assert not os.path.lexists(lock)


def test_a_generator_parameter_a_scenario_cannot_take_is_a_message_not_a_traceback(usvlab_cmd, tmp_path):
    out = tmp_path / "g"
    args = [*usvlab_cmd, "generate", "random_encounters", "--count", "2", "--out", str(out), "--set", "name=../x"]
    p = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "generator 'random_encounters'" in p.stderr and "cannot be a folder name" in p.stderr
    assert "Traceback" not in p.stderr and not out.exists() and not (tmp_path / "x").exists()


def test_seeds_beyond_the_table_s_int64_are_refused_where_they_are_parsed(usvlab_cmd, tmp_path):
    args = [*usvlab_cmd, "generate", "colreg", "--count", "1", "--out", str(tmp_path / "g"), "--seed", str(2**64)]
    p = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--seed" in p.stderr and not (tmp_path / "g").exists()
    manifest = tmp_path / "m.yaml"
    manifest.write_text(f"name: m\nseed: {2**63}\nitems:\n  - generate: colreg\n    count: 1\n")
    p = subprocess.run([*usvlab_cmd, "batch", str(manifest), "--out", str(tmp_path / "st")], capture_output=True, text=True)
    assert p.returncode == 2 and "seed" in p.stderr and "Traceback" not in p.stderr
