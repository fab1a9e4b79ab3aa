"""Ctrl-C of a real ``asvsim run`` leaves the output folder whole (#18, interrupted runs).

asvsim/io.py output_folder writes into a hidden temporary folder beside ``--out``
(``.NAME.<random>.partial``) and renames it into place when complete; an existing folder is
renamed aside (``.NAME.<random>.old``) for the swap and deleted after. So at any moment the
target is either absent, the old folder intact, or the new one complete, and no temporary
folder survives a SIGINT (the KeyboardInterrupt unwinds through output_folder's cleanup).

Each test starts ``python -m asvsim run`` as a subprocess, sends SIGINT at a point (fixed
delays, or once the first file has appeared in the temporary folder: the case of the issue,
a folder holding only track.csv) and checks the folder against its manifest.json (every file
listed, sha256 and size equal, nothing extra). A run that completes before the signal must
leave the complete new folder. Wall times on a loaded 2-core machine vary a lot, so the fixed
delays land at different stages from run to run; the "first file" tests do not depend on it.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "calib_racetrack.toml"
#: shorten the run: about 4 minutes of simulated time instead of 25 (a few seconds of CPU)
SHORT_DURATION = "max_duration_s = 240.0"
POLL_S = 0.01
#: longest wait for a run or an interrupted run to end (a loaded machine)
RUN_TIMEOUT_S = 600.0
#: exit status of a command ended by Ctrl-C (asvsim/cli.py: 128 + SIGINT); a SIGINT during
#: the interpreter's first imports, before asvsim.cli.main runs, ends it by the signal itself
#: (status -SIGINT, with a traceback instead of the one-line message), and so, in some runs,
#: does one caught by asvsim.cli.main (status -SIGINT after its "interrupted" line; not
#: explained yet: see docs/testing.md)
EXIT_INTERRUPTED = 130
INTERRUPTED = (EXIT_INTERRUPTED, -signal.SIGINT)


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    text = SCENARIO.read_text()
    assert "max_duration_s = 1500.0" in text
    path = tmp_path_factory.mktemp("scenario") / "short.toml"
    path.write_text(text.replace("max_duration_s = 1500.0", SHORT_DURATION))
    return path


def start_run(scenario: Path, out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "asvsim", "run", str(scenario), "--out", str(out), "--quiet"]
    return subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=out.parent,
        # a parent that ignores SIGINT (a background job) would hand that on: restore the default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def interrupt(proc: subprocess.Popen) -> tuple[int, str]:
    """SIGINT the run (if still running) and wait for it; (exit status, stderr)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=RUN_TIMEOUT_S)
    return proc.returncode, err.decode()


def temporaries(out: Path) -> list[Path]:
    """Temporary folders output_folder makes beside ``out``."""
    return sorted(p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def folder_state(out: Path) -> dict[str, tuple[str, int]]:
    """{path: (sha256, bytes)} of the files in ``out`` (manifest.json excluded)."""
    state = {}
    for p in sorted(q for q in out.rglob("*") if q.is_file()):
        rel = p.relative_to(out).as_posix()
        if rel != "manifest.json":
            state[rel] = (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_size)
    return state


def assert_complete(out: Path) -> dict:
    """``out`` holds exactly the files its manifest.json lists, with their checksums."""
    manifest = json.loads((out / "manifest.json").read_text())
    listed = {f["path"]: (f["sha256"], f["bytes"]) for f in manifest["files"]}
    assert folder_state(out) == listed
    assert {"track.csv", "log.csv", "truth.json", "metrics.json"} <= set(listed)
    return manifest


def assert_whole(out: Path, rc: int, err: str, old: dict | None) -> str:
    """After a run ended with status ``rc``: the old folder intact, nothing, or the complete
    new one; never a temporary folder. Returns which."""
    assert temporaries(out) == [], f"left behind: {temporaries(out)}"
    if rc in INTERRUPTED:
        assert "asvsim run: interrupted" in err or (rc != EXIT_INTERRUPTED and "KeyboardInterrupt" in err)
        if old is None:
            assert not out.exists(), f"interrupted run left {sorted(os.listdir(out))}"
            return "absent"
        assert json.loads((out / "manifest.json").read_text()) == old
        assert_complete(out)
        return "old"
    assert rc == 0, err
    assert_complete(out)
    return "new"


@pytest.fixture(scope="module")
def complete(scenario, tmp_path_factory) -> tuple[Path, dict]:
    """A complete folder written by a full run, and its manifest."""
    out = tmp_path_factory.mktemp("complete") / "run"
    proc = start_run(scenario, out)
    _, err = proc.communicate(timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, err.decode()
    return out, assert_complete(out)


@pytest.mark.parametrize("delay_s", [0.5, 2.0])
def test_sigint_early_leaves_nothing(scenario, tmp_path, delay_s):
    out = tmp_path / "run"
    proc = start_run(scenario, out)
    time.sleep(delay_s)
    rc, err = interrupt(proc)
    assert assert_whole(out, rc, err, None) in ("absent", "new")


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [5.0, 10.0])
def test_sigint_later_leaves_nothing_or_the_complete_folder(scenario, tmp_path, delay_s):
    out = tmp_path / "run"
    proc = start_run(scenario, out)
    time.sleep(delay_s)
    rc, err = interrupt(proc)
    assert assert_whole(out, rc, err, None) in ("absent", "new")


def wait_for_first_file(proc: subprocess.Popen, out: Path) -> bool:
    """Poll until a file appears in a temporary folder beside ``out``; False if the run ended."""
    while proc.poll() is None:
        for tmp in temporaries(out):
            if tmp.name.endswith(".partial") and any(p.is_file() for p in tmp.rglob("*")):
                return True
        time.sleep(POLL_S)
    return False


@pytest.mark.slow
def test_sigint_after_the_first_output_file_leaves_nothing(scenario, tmp_path):
    """The issue's case: interrupted once track.csv is written; before the fix this left a
    folder holding only track.csv."""
    out = tmp_path / "run"
    proc = start_run(scenario, out)
    assert wait_for_first_file(proc, out), "the run ended before writing into its temporary folder"
    rc, err = interrupt(proc)
    assert rc == EXIT_INTERRUPTED, err
    assert assert_whole(out, rc, err, None) == "absent"


@pytest.mark.slow
@pytest.mark.parametrize("when", ["2s", "first_file"])
def test_sigint_over_a_complete_folder_keeps_it_intact(scenario, complete, tmp_path, when):
    """A re-run over a complete folder, interrupted: the old folder with the same manifest
    and checksums (or, had it finished, the complete new one), never a mix."""
    import shutil

    src, manifest = complete
    out = tmp_path / "run"
    shutil.copytree(src, out)
    old = json.loads((out / "manifest.json").read_text())
    assert old == manifest
    proc = start_run(scenario, out)
    if when == "2s":
        time.sleep(2.0)
    else:
        assert wait_for_first_file(proc, out)
    rc, err = interrupt(proc)
    state = assert_whole(out, rc, err, old)
    assert state == "old" if when == "first_file" else state in ("old", "new")


@pytest.mark.slow
def test_a_partial_folder_left_by_sigkill_is_cleaned_by_the_next_run(scenario, tmp_path):
    """SIGKILL cannot be caught: the temporary folder stays. The next run should remove it."""
    out = tmp_path / "run"
    proc = start_run(scenario, out)
    assert wait_for_first_file(proc, out)
    proc.kill()
    proc.communicate(timeout=RUN_TIMEOUT_S)
    left = temporaries(out)
    assert left and all(p.name.endswith(".partial") for p in left)  # marked: hidden, .partial
    assert not out.exists()
    proc = start_run(scenario, out)
    _, err = proc.communicate(timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, err.decode()
    assert_complete(out)
    assert temporaries(out) == []


def test_only_temporaries_of_dead_writers_on_this_host_are_removed(tmp_path):
    import socket

    from asvsim.io import WRITER_NAME, remove_stale_temporaries

    host, dead = socket.gethostname(), 2**22 + 12345  # above the default pid_max: no such process
    cases = {"dead": f"{host} {dead}", "live": f"{host} {os.getpid()}", "other": f"elsewhere {dead}"}
    for name, writer in (*cases.items(), ("unmarked", None)):
        p = tmp_path / f".run.{name}.partial"
        p.mkdir()
        if writer is not None:
            (p / WRITER_NAME).write_text(writer)
    (tmp_path / ".other.x.partial").mkdir()  # another target's folder
    removed = remove_stale_temporaries(tmp_path / "run")
    assert [p.name for p in removed] == [".run.dead.partial"]
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == [".other.x.partial", ".run.live.partial", ".run.other.partial", ".run.unmarked.partial"]
