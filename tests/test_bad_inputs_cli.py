"""The catalogue of bad inputs: each is refused with a clear error, never a traceback, a hang or a blow-up.

One case per input. Command-line cases assert exit code 2, a phrase of the one-line
message, and that no traceback reaches stderr; API cases assert the error type and a
phrase of its message.
"""

from __future__ import annotations

import http.server
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import popbal
import popbal.memory
from popbal.cli import main
from popbal.io import write_grid_vtu
from popbal.io.run_folder import OutputFolderError
from popbal.memory import InsufficientMemoryError
from popbal.sweep import run_sweep
from popbal.sweep.connection import SchedulerUnreachable

#: Memory the legal but too-large 3000 × 3000 grid is checked against (the audit's machine had 16 GB).
SIXTEEN_GB = 16e9


class QuietHandler(http.server.BaseHTTPRequestHandler):
    """Answers every request with an error page, logging nothing."""

    def log_message(self, *args) -> None:
        pass


@pytest.fixture(scope="module")
def http_server():
    """Address of a local HTTP server: it accepts connections but does not speak Dask's protocol."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), QuietHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.fixture(scope="module")
def silent_server():
    """Address of a local port that accepts connections and never answers."""
    with socket.socket() as listening:
        listening.bind(("127.0.0.1", 0))
        listening.listen(8)
        yield f"tcp://127.0.0.1:{listening.getsockname()[1]}"


@pytest.fixture(scope="module")
def closed_port() -> str:
    """Address of a local port nothing listens on (bound once to find a free number, then closed)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    return f"tcp://127.0.0.1:{port}"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """Damaged or unsuitable input files, and paths that cannot be output folders."""
    folder = tmp_path_factory.mktemp("bad-inputs")
    plain = folder / "plain.txt"
    plain.write_text("not a folder\n")
    binary = folder / "binary.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    text = folder / "observed.npz"
    text.write_text("size_ratios,counts\n2.1,5\n")
    field = popbal.perpetual_avalanche((8, 4))
    nan_vtu = folder / "nan.vtu"
    cells = {"density": np.full(field.shape, np.nan), "mask": np.ones(field.shape)}
    write_grid_vtu(nan_vtu, field.grid, cells)
    return {"folder": folder, "file": plain, "binary": binary, "text_npz": text, "nan_vtu": nan_vtu}


def unwritable_folder(files: dict[str, Path]) -> Path:
    """A folder in which nothing can be created: read-only for users, /sys for root (who ignores modes)."""
    if os.geteuid() == 0:
        return Path("/sys/popbal-out")
    locked = files["folder"] / "locked"
    locked.mkdir(exist_ok=True)
    locked.chmod(0o500)
    return locked / "out"


def cli_error(argv: list[str], capsys) -> str:
    """stderr of ``popbal argv``, which must exit with code 2 and print no traceback."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert "Traceback" not in err
    return err


# ---------------------------------------------------------------------- command line
CLI_CASES = {
    "negative grid": (["steady", "--grid", "-5x10"], "at least 2 cells along each axis"),
    "1x1 grid": (["steady", "--grid", "1x1"], "at least 2 cells along each axis"),
    "2x1 grid": (["evolve", "--grid", "2x1"], "at least 2 cells along each axis"),
    "negative seeds": (["ftle", "--seeds", "-3x3"], "at least 2 cells along each axis"),
    "grid of 1e10 cells": (["steady", "--grid", "100000x100000"], "needs about"),
    "binary run file": (["run", "{binary}"], "not a text file (byte 0 is not UTF-8)"),
    "observations not npz": (["fit", "{text_npz}", "--grid", "8x4"], "is not an .npz archive"),
    "all-NaN density": (["show", "{nan_vtu}"], "holds no finite value"),
    "out is a file": (["steady", "--grid", "8x4", "--out", "{file}"], "is an existing file"),
    "out under a file": (["evolve", "--grid", "8x4", "--out", "{file}/run"], "is a file, not a folder"),
    "sweep out under a file": (["sweep", "--grid", "8x4", "--out", "{file}/sweep"], "is a file, not a folder"),
    "mixture out is a file": (
        ["mixture", "--sizes", "1,2", "--fractions", "0.5,0.5", "--grid", "8x4", "--out", "{file}"],
        "is an existing file",
    ),
}


@pytest.mark.parametrize("case", CLI_CASES)
def test_command_line_refuses(case, files, capsys) -> None:
    argv, phrase = CLI_CASES[case]
    argv = [token.format(**files) for token in argv]
    assert phrase in cli_error(argv, capsys)


def test_unwritable_output_folder_is_refused_before_solving(files, capsys, monkeypatch) -> None:
    solved = []
    monkeypatch.setattr("popbal.commands.steady.steady_intruder", lambda *args, **kwargs: solved.append(args))
    err = cli_error(["steady", "--grid", "8x4", "--out", str(unwritable_folder(files))], capsys)
    assert "cannot write the output folder" in err and not solved


def test_huge_grid_is_refused_within_a_second_with_both_amounts(capsys) -> None:
    start = time.perf_counter()
    err = cli_error(["steady", "--grid", "100000x100000"], capsys)
    assert time.perf_counter() - start < 1.0
    assert "needs about 27.8 TB of memory" in err and "GB is available" in err


def test_legal_but_too_large_grid_is_refused(capsys, monkeypatch) -> None:
    monkeypatch.setattr(popbal.memory, "available_memory", lambda: SIXTEEN_GB)
    start = time.perf_counter()
    err = cli_error(["steady", "--grid", "3000x3000"], capsys)
    assert time.perf_counter() - start < 1.0
    assert "a steady solve on 3000 × 3000 cells needs about 25 GB of memory, but only 16 GB is available" in err


def test_mixture_memory_grows_with_the_classes(capsys, monkeypatch) -> None:
    monkeypatch.setattr(popbal.memory, "available_memory", lambda: SIXTEEN_GB)
    argv = ["mixture", "--lognormal", "1,0.3,256", "--grid", "1000x200"]
    assert "a mixture solve of 256 size classes on 1000 × 200 cells needs about 65" in cli_error(argv, capsys)
    # the estimate is linear in the classes and bounds the measured peaks: 64 classes on the default grid
    # peaked at 1 396 MB RSS, 175 MB of it there before the solve (validation/bench_mixture.py)
    assert 1.22e9 < popbal.memory.task_memory_estimate((248, 50), "mixture", n_classes=64) < 1.5e9


@pytest.mark.parametrize("server", ["http_server", "silent_server", "closed_port"])
def test_sweep_scheduler_that_is_not_dask_fails_fast(server, request, capsys) -> None:
    address = request.getfixturevalue(server)
    phrase = "could not connect" if server == "closed_port" else "did not answer as a Dask scheduler"
    start = time.perf_counter()
    err = cli_error(
        [
            "sweep",
            "--grid",
            "8x4",
            "--ratio",
            "2.1",
            "--scheduler",
            address,
            "--scheduler-timeout",
            "1",
            "--out",
            str(request.getfixturevalue("tmp_path")),
        ],
        capsys,
    )
    assert time.perf_counter() - start < 10.0  # 1 s to connect, 1 s to answer, and the field
    assert phrase in err and address in err and err.count("\n") == 1


def test_negative_grid_from_a_shell_prints_one_line() -> None:
    done = subprocess.run([sys.executable, "-m", "popbal.cli", "steady", "--grid", "-5x10"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.splitlines()[-1].endswith("grid needs at least 2 cells along each axis, e.g. 248x50; got '-5x10'")


# ------------------------------------------------------------------------------- API
@pytest.fixture(scope="module")
def field() -> popbal.KinematicField:
    return popbal.perpetual_avalanche((8, 4))


API_CASES = {
    "c as a string": (lambda f: popbal.steady_intruder(f, 3.4, c="22"), TypeError, "got the str '22'; pass 22.0"),
    "tau as a string": (lambda f: popbal.steady_intruder(f, 3.4, tau="1e-3"), TypeError, "tau (correlation time)"),
    "size ratio as a string": (lambda f: popbal.steady_intruder(f, "3.4"), TypeError, "size_ratio must be a number"),
    "t_end as a string": (lambda f: popbal.evolve_intruder(f, 2.1, "10"), TypeError, "t_end must be a number"),
    "dt as a bool": (lambda f: popbal.evolve_intruder(f, 2.1, 1.0, dt=True), TypeError, "dt must be a number"),
    "n_snapshots as a string": (
        lambda f: popbal.evolve_intruder(f, 2.1, 1.0, n_snapshots="3"),
        TypeError,
        "n_snapshots must be an integer",
    ),
    "field parameter as a string": (lambda f: popbal.perpetual_avalanche((8, 4), u_b="0.19"), TypeError, "u_b must be a number"),
    "grid of 1e10 cells": (lambda f: popbal.perpetual_avalanche((100_000, 100_000)), InsufficientMemoryError, "building the field"),
    "output folder is a file": (lambda f: popbal.io.run_folder.require_writable_folder(Path(__file__)), OutputFolderError, "existing file"),
}


@pytest.mark.parametrize("case", API_CASES)
def test_api_refuses(case, field) -> None:
    call, error, phrase = API_CASES[case]
    with pytest.raises(error) as caught:
        call(field)
    assert phrase in str(caught.value)


@pytest.mark.parametrize(
    "server, phrase",
    [("http_server", "did not answer"), ("silent_server", "did not answer"), ("closed_port", "could not connect")],
)
def test_run_sweep_scheduler_timeout(server, phrase, request, field, tmp_path) -> None:
    address = request.getfixturevalue(server)
    with pytest.raises(SchedulerUnreachable, match=phrase):
        run_sweep(field, [2.1], [22.0], [1e-3], tmp_path / "s.nc", scheduler=address, connect_timeout=0.5)
