"""Bounded inputs: file size, nesting depth, node count, seeds and worker counts have limits, and
going past one gives a short message naming the file and the limit (never a traceback, a
RecursionError or a MemoryError).  Each case runs through the real command and at the function level."""

from __future__ import annotations

import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

from usvlab.contract.errors import ConfigError
from usvlab.sim import config
from usvlab.sim.config import (
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_SEED,
    MAX_YAML_NODES,
    LimitError,
    data_bounds,
    load_toml,
    load_yaml,
    read_config_file,
    read_text_bounded,
    resolve_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
CROSSING = ROOT / "scenarios" / "examples" / "crossing.yaml"
VALID = CROSSING.read_text()


def cli(usvlab_cmd, cwd, *args, timeout=120):
    env = {**os.environ, "COLUMNS": "400"}  # one line per message in typer's error box
    return subprocess.run([*usvlab_cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)


def assert_refused(p, *needles):
    err = p.stderr
    assert p.returncode == 2, p.stdout + err
    for bad in ("Traceback", "RecursionError", "MemoryError"):
        assert bad not in err and bad not in p.stdout, err
    for n in needles:
        assert n in err, err
    assert len(err) < 2000, err


def toml_scenario(waypoints: int) -> str:
    points = "".join(f"[{i}.0, 0.0],\n" for i in range(1, waypoints + 1))
    return (
        'name = "big"\nduration = 10.0\n[own_ship]\nposition = [0.0, 0.0]\nheading = 0.0\nspeed = 4.0\n'
        f"waypoints = [\n{points}]\n"
    )


# --------------------------------------------------------------------------- size
def test_a_file_over_the_size_cap_is_refused_naming_the_file_and_the_cap(usvlab_cmd, tmp_path):
    body = ("# " + "x" * 97 + "\n") * (MAX_FILE_BYTES // 100)
    (tmp_path / "big.yaml").write_text(body + "#" * (MAX_FILE_BYTES - len(body)) + "\n")
    assert (tmp_path / "big.yaml").stat().st_size == MAX_FILE_BYTES + 1
    p = cli(usvlab_cmd, tmp_path, "validate", "big.yaml")
    assert_refused(p, "big.yaml", "larger than the limit of 16 MiB")


def test_the_cap_is_exact_and_documented(tmp_path, monkeypatch):
    assert MAX_FILE_BYTES == 16 * 2**20 and "MAX_FILE_BYTES" in (config.read_text_bounded.__doc__ or "")
    monkeypatch.setattr(config, "MAX_FILE_BYTES", 64)
    f = tmp_path / "s.yaml"
    f.write_text("name: x\n" + "#" * 55 + "\n")  # 64 bytes
    assert f.stat().st_size == 64 and read_config_file(f) == {"name": "x"}
    f.write_text("name: x\n" + "#" * 56 + "\n")
    with pytest.raises(ConfigError, match=r"s\.yaml(.|\n)*larger than the limit of 64 bytes"):
        read_config_file(f)


def test_a_device_is_refused_without_reading_it(usvlab_cmd, tmp_path):
    p = cli(usvlab_cmd, tmp_path, "validate", "/dev/zero", timeout=60)
    assert_refused(p, "/dev/zero", "a device")
    with pytest.raises(ConfigError, match="a device"):
        read_config_file("/dev/zero")
    with pytest.raises(ConfigError, match="a folder"):
        read_config_file(tmp_path)


class EndlessWriter(threading.Thread):
    """Writes ``payload`` into a FIFO, then (``endless``) zeros until the reader closes it."""

    def __init__(self, fifo: Path, payload: bytes = b"", endless: bool = True) -> None:
        super().__init__(daemon=True)
        self.fifo, self.payload, self.endless, self.written = fifo, payload, endless, 0

    def run(self) -> None:
        try:
            with open(self.fifo, "wb") as f:
                f.write(self.payload)
                while self.endless:
                    self.written += f.write(b"#" * 65536)
        except BrokenPipeError:
            pass

    def finish(self) -> None:
        self.join(timeout=30)
        if self.is_alive():  # the reader never opened the FIFO: let the writer's open return
            os.close(os.open(self.fifo, os.O_RDONLY | os.O_NONBLOCK))
            self.join(timeout=30)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_pipe_is_read_bounded(usvlab_cmd, tmp_path):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    writer = EndlessWriter(fifo)
    writer.start()
    try:
        p = cli(usvlab_cmd, tmp_path, "validate", "pipe.yaml", timeout=120)
    finally:
        writer.finish()
    assert_refused(p, "pipe.yaml", "larger than the limit of 16 MiB")
    assert writer.written < MAX_FILE_BYTES + 2**20  # the reader stopped soon after the cap
    writer = EndlessWriter(fifo, VALID.encode(), endless=False)  # a pipe reports size 0 and is read all the same
    writer.start()
    try:
        p = cli(usvlab_cmd, tmp_path, "validate", "pipe.yaml", timeout=120)
    finally:
        writer.finish()
    assert p.returncode == 0 and "valid scenario 'crossing'" in p.stdout, p.stderr


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_read_text_bounded_stops_at_the_cap_plus_one_byte(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    writer = EndlessWriter(fifo)
    writer.start()
    try:
        with pytest.raises(ConfigError, match="larger than the limit of 1000 bytes"):
            read_text_bounded(fifo, limit=1000)
    finally:
        writer.finish()
    assert writer.written < 2**20


def test_text_is_read_as_before(tmp_path):
    f = tmp_path / "crlf.yaml"
    f.write_bytes(VALID.replace("\n", "\r\n").encode())
    assert read_config_file(f) == yaml.safe_load(VALID)
    f.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ConfigError, match=r"not a UTF-8 text file \(byte 9"):
        read_config_file(f)
    with pytest.raises(ConfigError, match="file not found"):
        read_config_file(tmp_path / "missing.yaml")


# --------------------------------------------------------------------------- nesting depth
def nested_block_yaml(levels: int) -> str:
    return "".join("  " * i + "a:\n" for i in range(levels)) + "  " * levels + "b: 1\n"


DEEP = {
    "flow.yaml": "name: " + "[" * 10_000 + "]" * 10_000 + "\n",
    "block.yaml": nested_block_yaml(600),
    "arrays.toml": "x = " + "[" * 10_000 + "]" * 10_000 + "\n",
    "inline.toml": "x = " + "{a = " * 10_000 + "1" + "}" * 10_000 + "\n",
    "dotted.toml": "a" + ".a" * 10_000 + " = 1\n",
    "header.toml": "[a" + ".a" * 10_000 + "]\nb = 1\n",
}


@pytest.mark.parametrize("name", sorted(DEEP))
def test_deep_nesting_is_refused_with_a_message(usvlab_cmd, tmp_path, name):
    (tmp_path / name).write_text(DEEP[name])
    p = cli(usvlab_cmd, tmp_path, "validate", name, timeout=60)
    assert_refused(p, name, "nested too deeply", f"limit {MAX_DEPTH}")


@pytest.mark.parametrize("fmt", ["yaml", "toml"])
def test_the_depth_limit_is_exact_in_both_formats(fmt):
    # the top-level mapping is the first level, each bracket one more
    def text(brackets: int) -> str:
        sep = ": " if fmt == "yaml" else " = "
        return "x" + sep + "[" * brackets + "1" + "]" * brackets + "\n"

    load = load_yaml if fmt == "yaml" else load_toml
    ok = load(text(MAX_DEPTH - 1))
    assert data_bounds(ok)[1] == MAX_DEPTH
    with pytest.raises(LimitError, match="nested too deeply"):
        load(text(MAX_DEPTH))


def test_deep_nesting_through_aliases_is_refused():
    deep = "[" * 30 + "%s" + "]" * 30
    text = f"a: &a {deep % 1}\nb: &b {deep % '*a'}\nc: &c {deep % '*b'}\n"
    with pytest.raises(LimitError, match=r"nests 91 levels deep through its aliases \(limit 64\)"):
        load_yaml(text)


@pytest.mark.parametrize("levels", [MAX_DEPTH - 1, MAX_DEPTH])
def test_the_depth_limit_through_aliases_is_exact(levels):
    # x{levels-1} nests `levels` lists through a chain of aliases, below the top mapping
    chain = ["x0: &x0 [1]"] + [f"x{i}: &x{i} [*x{i - 1}]" for i in range(1, levels)]
    text = "\n".join(chain) + "\n"
    if levels < MAX_DEPTH:
        assert data_bounds(load_yaml(text)) == (1 + levels + sum(i + 2 for i in range(levels)), MAX_DEPTH)
    else:
        with pytest.raises(LimitError, match=f"nests {MAX_DEPTH + 1} levels deep through its aliases"):
            load_yaml(text)


def test_a_recursive_alias_is_refused():
    with pytest.raises(yaml.YAMLError, match="recursive alias"):
        load_yaml("a: &a [*a]\n")


# --------------------------------------------------------------------------- node count
def test_a_large_file_without_aliases_is_not_called_an_alias_expansion(usvlab_cmd, tmp_path):
    points = "".join(f"    - [{i}.0, 0.0]\n" for i in range(1, MAX_YAML_NODES // 3 + 10))
    (tmp_path / "big.yaml").write_text(
        f"name: big\nduration: 10.0\nown_ship:\n  position: [0.0, 0.0]\n  heading: 0.0\n  speed: 4.0\n  waypoints:\n{points}"
    )
    p = cli(usvlab_cmd, tmp_path, "validate", "big.yaml")
    assert_refused(p, "big.yaml", "too many nodes", f"limit {MAX_YAML_NODES}")
    assert "alias" not in p.stderr


def test_the_node_limit_applies_to_toml(usvlab_cmd, tmp_path):
    (tmp_path / "big.toml").write_text(toml_scenario(100_000))
    p = cli(usvlab_cmd, tmp_path, "validate", "big.toml")
    assert_refused(p, "big.toml", "too many nodes", f"limit {MAX_YAML_NODES}")
    assert "alias" not in p.stderr


def test_aliases_are_named_when_they_are_the_cause(monkeypatch):
    monkeypatch.setattr(config, "MAX_YAML_NODES", 50)
    with pytest.raises(LimitError, match="too many nodes") as plain:
        load_yaml("[" + ", ".join(["1"] * 50) + "]")
    assert "alias" not in str(plain.value)
    with pytest.raises(LimitError, match="expands to 64 nodes through its aliases"):
        load_yaml("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: [*a, *a, *a, *a, *a]\n")


def test_both_formats_count_nodes_alike(monkeypatch):
    monkeypatch.setattr(config, "MAX_YAML_NODES", 5 + 3 * 20)  # {own_ship: {waypoints: [20 points]}}: 65 nodes
    for n, fits in ((20, True), (21, False)):
        data = {"own_ship": {"waypoints": [[float(i), 0.0] for i in range(n)]}}
        toml_text = "[own_ship]\nwaypoints = [" + ", ".join(f"[{i}.0, 0.0]" for i in range(n)) + "]\n"
        for load, text in ((load_yaml, yaml.safe_dump(data)), (load_toml, toml_text)):
            if fits:
                assert load(text) == data
            else:
                with pytest.raises(LimitError, match="too many nodes"):
                    load(text)


# --------------------------------------------------------------------------- seeds
def test_seeds_fit_the_results_table():
    assert MAX_SEED == 2**63 - 1 and int(np.int64(MAX_SEED)) == MAX_SEED
    data = yaml.safe_load(VALID)
    assert resolve_scenario({**data, "seed": MAX_SEED}).seed == MAX_SEED
    for bad in (MAX_SEED + 1, 2**64, -1):
        with pytest.raises(ConfigError, match="seed"):
            resolve_scenario({**data, "seed": bad})


@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_seed_too_large_is_refused_by_the_command(usvlab_cmd, tmp_path, command):
    (tmp_path / "s.yaml").write_text(VALID)
    extra = ["--out", "out", "--no-figures"] if command == "run" else []
    p = cli(usvlab_cmd, tmp_path, command, "s.yaml", "--set", f"seed={2**64}", *extra)
    assert_refused(p, "s.yaml", "seed", str(MAX_SEED))
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- workers
@pytest.mark.parametrize("command, option", [("compare", "--workers"), ("montecarlo", "--jobs")])
def test_a_negative_worker_count_is_refused(usvlab_cmd, tmp_path, command, option):
    (tmp_path / "s.yaml").write_text(VALID)
    (tmp_path / "mc.yaml").write_text("name: mc\nbase: paper/head_on\nruns: 1\npolicies: [none]\n")
    target = "s.yaml" if command == "compare" else "mc.yaml"
    p = cli(usvlab_cmd, tmp_path, command, target, option, "-3", "--out", "out")
    assert_refused(p, "'--workers'", "greater than or equal to 0")
    assert not (tmp_path / "out").exists()
