"""The campaign as deployed on a cluster: a real `dask scheduler` and `dask worker` processes
started from other folders with another HOME and cache, one (as root, where `unshare -m` works)
in a mount namespace that hides the client's folder as a remote machine would; the client
elsewhere. Rows equal a LocalCluster campaign's bit for bit; a model edited between two
campaigns on the same cluster gives the new model's rows; a worker killed mid-campaign has its
runs redone once; every way of not reaching the cluster is one line, exit 2, nothing written.
Mirrors simulate/bundle.py and simulate/cluster.py."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from smcgen.derive.errors import ModelError
from smcgen.simulate.bundle import pack
from smcgen.simulate.campaign import Options, run_draw

from .support import ROOT, model

pytestmark = pytest.mark.slow  # make test-quick leaves this module out

DASK = Path(sys.executable).parent / "dask"
RUNS, DURATION = "4", "0.5"


def _smcgen(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "smcgen", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def _rows(folder: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"}
            for r in pq.read_table(folder / "runs.parquet").to_pylist()]


def _one_line_exit_2(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-3000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def _can_unshare() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    return subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


class Cluster:
    """A scheduler and workers as separate processes, each in a folder of its own."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        d = root / "scheduler"
        d.mkdir(parents=True)
        file = d / "scheduler.json"
        self._start([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--no-dashboard", "--scheduler-file", str(file)], d)
        for _ in range(300):
            if file.is_file() and file.stat().st_size:
                break
            time.sleep(0.1)
        self.address = json.loads(file.read_text())["address"]

    def _start(self, cmd: list[str], cwd: Path, env: dict | None = None) -> subprocess.Popen:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        self.procs.append(proc)
        return proc

    def add_worker(self, name: str, hide: Path | None = None) -> None:
        d = self.root / name
        d.mkdir()
        env = {**os.environ, "HOME": str(d), "SMCGEN_CACHE_DIR": str(d / "cache")}
        cmd = [str(DASK), "worker", self.address, "--nthreads", "1", "--no-dashboard",
               "--name", name]
        if hide is not None:  # the client's folder is an empty tmpfs in the worker's view
            cmd = ["unshare", "-m", "--propagation", "private", "sh", "-c",
                   f"mount -t tmpfs none '{hide}' && exec \"$@\"", "sh", *cmd]
        self.workers.append(self._start(cmd, d, env))

    def wait_for(self, count: int) -> None:
        from dask.distributed import Client

        with Client(self.address, timeout="20s") as c:
            c.wait_for_workers(count, timeout=60)

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def client_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The client's own copy of ETS-MARSE's model, scenario and generated code."""
    d = tmp_path_factory.mktemp("client")
    shutil.copy(ROOT / "models" / "ets_marse.toml", d / "arm.toml")
    (d / "scenarios").mkdir()
    shutil.copy(ROOT / "models" / "scenarios" / "ets_marse.toml", d / "scenarios" / "arm.toml")
    assert _smcgen("generate", "arm.toml", cwd=d).returncode == 0
    return d


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory, client_folder: Path) -> Iterator[Cluster]:
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        c.add_worker("w1")
        c.add_worker("w2", hide=client_folder if _can_unshare() else None)
        c.wait_for(2)
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def local_rows(client_folder: Path) -> list[dict]:
    p = _smcgen("campaign", "arm.toml", "--runs", RUNS, "--duration", DURATION, "--out",
                "local", "--no-progress", cwd=client_folder)
    assert p.returncode == 0, p.stderr
    return _rows(client_folder / "local")


def test_rows_on_a_real_cluster_equal_a_local_clusters(client_folder: Path, cluster: Cluster,
                                                       local_rows: list[dict]) -> None:
    p = _smcgen("campaign", "arm.toml", "--runs", RUNS, "--duration", DURATION, "--out",
                "remote", "--no-progress", "--scheduler", cluster.address, cwd=client_folder)
    assert p.returncode == 0, p.stderr
    assert _rows(client_folder / "remote") == local_rows
    # each worker unpacked the inputs into its own cache, under the content's key
    for name in ("w1", "w2"):
        assert list((cluster.root / name / "cache" / "campaign").iterdir()), name


def test_a_model_edited_between_campaigns_gives_its_own_rows(client_folder: Path,
                                                             cluster: Cluster,
                                                             local_rows: list[dict]) -> None:
    edited = client_folder / "edited"
    edited.mkdir()
    text = (client_folder / "arm.toml").read_text()
    (edited / "arm.toml").write_text(text.replace("\nk = 15", "\nk = 12", 1))
    (edited / "scenarios").mkdir()
    shutil.copy(client_folder / "scenarios" / "arm.toml", edited / "scenarios" / "arm.toml")
    assert _smcgen("generate", "arm.toml", cwd=edited).returncode == 0
    p = _smcgen("campaign", "arm.toml", "--runs", RUNS, "--duration", DURATION, "--out",
                "camp", "--no-progress", "--scheduler", cluster.address, cwd=edited)
    assert p.returncode == 0, p.stderr
    rows = _rows(edited / "camp")
    assert {r["model_sha256"] for r in rows} != {r["model_sha256"] for r in local_rows}
    assert [r["nsotsmc_rms_error_deg"] for r in rows] != \
        [r["nsotsmc_rms_error_deg"] for r in local_rows]
    assert [r["wearer_mass_kg"] for r in rows] == [r["wearer_mass_kg"] for r in local_rows]


def test_a_killed_workers_runs_are_redone_once(client_folder: Path, cluster: Cluster) -> None:
    """A worker killed (-9) while it runs draws: its runs are redone elsewhere, every row is
    there once and equals an uninterrupted campaign's. --substeps 40 makes each draw last long
    enough to be caught running."""
    from dask.distributed import Client

    out = client_folder / "killed"
    args = ["--runs", "12", "--duration", "2", "--substeps", "40", "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "smcgen", "campaign", "arm.toml", *args,
                             "--out", str(out), "--scheduler", cluster.address],
                            cwd=client_folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    victim = None
    with Client(cluster.address, timeout="20s") as c:
        for _ in range(1200):  # until a worker is running a draw
            names = {a: w["name"] for a, w in c.scheduler_info()["workers"].items()}
            busy = [names[a] for a, keys in c.processing().items() if keys and a in names]
            if busy:
                victim = busy[0]
                break
            time.sleep(0.05)
    assert victim is not None, "no worker ever ran a draw"
    worker = cluster.workers[int(str(victim).removeprefix("w")) - 1]
    os.killpg(worker.pid, signal.SIGKILL)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    rows = _rows(out)
    assert [r["run"] for r in rows] == list(range(12))
    straight = _smcgen("campaign", "arm.toml", *args, "--out", "straight", cwd=client_folder)
    assert straight.returncode == 0, straight.stderr
    assert rows == _rows(client_folder / "straight")


def _fake_ssh_server(banner: bytes | None = b"SSH-2.0-OpenSSH_9.2p1 Debian-2\r\n",
                     ) -> tuple[int, threading.Event]:
    """A port that answers like sshd: its banner read as a Dask frame asks for 2.8 EiB. With
    no banner, a server that accepts and never speaks (it held a campaign for minutes)."""
    held = []
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    srv.settimeout(0.5)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            if banner is None:
                held.append(conn)
            else:
                conn.sendall(banner)
        srv.close()

    threading.Thread(target=serve, daemon=True).start()
    return srv.getsockname()[1], stop


def test_every_way_of_not_reaching_a_cluster_is_one_line(tmp_path: Path,
                                                         client_folder: Path) -> None:
    import http.server

    port, stop = _fake_ssh_server()
    silent, stop_silent = _fake_ssh_server(None)
    web = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=web.serve_forever, daemon=True).start()
    lonely = Cluster(tmp_path / "lonely")  # a scheduler without workers
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    free = closed.getsockname()[1]
    closed.close()
    try:
        cases = {"notanaddress": "not a scheduler address",
                 "http://127.0.0.1:8786": "not a scheduler address",
                 f"tcp://127.0.0.1:{free}": "nothing answers",
                 f"tcp://127.0.0.1:{port}": "not as a Dask scheduler",
                 f"tcp://127.0.0.1:{silent}": "not as a Dask scheduler",
                 f"tcp://127.0.0.1:{web.server_address[1]}": "not as a Dask scheduler",
                 lonely.address: "no worker joined"}
        for address, expected in cases.items():
            t0 = time.monotonic()
            line = _one_line_exit_2(_smcgen("campaign", "arm.toml", "--runs", "2", "--out",
                                            str(tmp_path / "out"), "--scheduler", address,
                                            "--worker-wait", "2", cwd=client_folder))
            assert "--scheduler" in line and expected in line, line
            assert time.monotonic() - t0 < 30, address
            assert not (tmp_path / "out").exists(), address
    finally:
        stop.set()
        stop_silent.set()
        web.shutdown()
        lonely.close()


def test_ctrl_c_on_a_local_cluster_is_one_line(client_folder: Path) -> None:
    out = client_folder / "interrupted"
    # 400 runs: far more than fit in the first part's 5 s, so the part the test waits for is
    # never the one written as the campaign ends (with 40 the whole campaign could fit in it,
    # and the Ctrl-C then met a finished run: exit 0, seen once under load)
    proc = subprocess.Popen([sys.executable, "-m", "smcgen", "campaign", "arm.toml", "--runs",
                             "400", "--duration", "1", "--out", str(out), "--no-progress"],
                            cwd=client_folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    for _ in range(600):  # until the first rows are flushed
        if list((out / "parts").glob("part-*.parquet")) if (out / "parts").is_dir() else []:
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines() == [
        f"smcgen campaign: interrupted; the finished runs are kept in {out}: the same command "
        "resumes"], stderr


def test_a_workers_failure_names_the_worker(tmp_path: Path, client_folder: Path) -> None:
    """A bundle whose code does not hash to what it claims (tampered in transit or a stale
    cache): the worker refuses it, and the message says where."""
    import dataclasses

    from smcgen.simulate.scenario import load_scenario

    m = model("ets_marse")
    b = pack(m, load_scenario(m), ROOT / "generated" / "ets_marse", None)
    files = tuple((n, d + b"\n" if n.endswith("_G0.c") else d) for n, d in b.generated)
    bad = dataclasses.replace(b, generated=files, code_sha256="0" * 64)
    os.environ["SMCGEN_CACHE_DIR"] = str(tmp_path / "cache")
    try:
        with pytest.raises(ModelError) as exc:
            run_draw(0, bad, Options(duration=0.1))
    finally:
        del os.environ["SMCGEN_CACHE_DIR"]
    assert exc.value.file.startswith("worker ") and "changed since smcgen wrote it" in str(exc.value)


def test_ctrl_c_and_a_lost_scheduler_on_a_real_cluster_are_one_line(tmp_path: Path,
                                                                    client_folder: Path) -> None:
    """Ctrl-C mid-campaign on a separate scheduler: exit 130, one line; then, resumed, the
    scheduler stopped under it: exit 2, one line naming --scheduler; the rows kept both times."""
    c = Cluster(tmp_path / "c")
    try:
        c.add_worker("w1")
        c.wait_for(1)
        out = tmp_path / "camp"
        cmd = [sys.executable, "-m", "smcgen", "campaign", "arm.toml", "--runs", "300",
               "--duration", "2", "--substeps", "20", "--no-progress", "--out", str(out),
               "--scheduler", c.address]

        def run_until_rows(stop) -> subprocess.CompletedProcess:
            proc = subprocess.Popen(cmd, cwd=client_folder, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, start_new_session=True)
            before = len(list((out / "parts").glob("part-*"))) if (out / "parts").is_dir() else 0
            for _ in range(600):  # until a new part of rows is flushed
                parts = list((out / "parts").glob("part-*")) if (out / "parts").is_dir() else []
                if len(parts) > before:
                    break
                time.sleep(0.1)
            stop(proc)
            _, err = proc.communicate(timeout=120)
            return subprocess.CompletedProcess(cmd, proc.returncode, "", err)

        interrupted = run_until_rows(lambda p: os.killpg(p.pid, signal.SIGINT))
        assert interrupted.returncode == 130, interrupted.stderr
        assert len(interrupted.stderr.strip().splitlines()) == 1, interrupted.stderr
        lost = run_until_rows(lambda p: os.killpg(c.procs[0].pid, signal.SIGKILL))
        line = _one_line_exit_2(lost)
        assert "--scheduler" in line and "lost the cluster" in line
        assert list((out / "parts").glob("part-*.parquet"))
    finally:
        c.close()
