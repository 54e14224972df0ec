"""A real dask.distributed deployment on 127.0.0.1 for the tests: a `dask scheduler` and
`dask worker` processes (each with its nanny) started from this venv, each in its own process
group, killed by pid after the test whatever happens."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HANG_S = 240  # a guard against a hung deployment, not a timing: the machine may be very loaded


def _dask(sub: str) -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script), sub] if script.exists() else [sys.executable, "-m",
                                                        f"distributed.cli.dask_{sub}"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Deployment:
    """A scheduler and its workers, each in its own process group so a kill takes the nanny and
    its worker process together; `stop` kills whatever is left.  `env`: the scheduler's extra
    environment (dask's configuration, DASK_...)."""

    def __init__(self, tmp: Path, env: dict | None = None):
        self.tmp, self.procs, self.workers = tmp, [], {}
        self.address = f"tcp://127.0.0.1:{_free_port()}"
        self.scheduler = self._start("scheduler", _dask("scheduler") + [
            "--host", "127.0.0.1", "--port", self.address.rsplit(":", 1)[1], "--no-dashboard"],
            env=env)

    def _start(self, name: str, cmd: list[str], root: Path = ROOT,
               env: dict | None = None) -> subprocess.Popen:
        # tests/ too: a test's own tasks (faulty_rows) are imported by the workers
        env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{root / 'tests'}",
               "OMP_NUM_THREADS": "1", **(env or {})}
        log = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT,
                             start_new_session=True)
        log.close()
        self.procs.append(p)
        return p

    def add_worker(self, name: str, root: Path = ROOT) -> None:
        self.workers[name] = self._start(name, _dask("worker") + [
            self.address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard", "--host",
            "127.0.0.1", "--name", name], root)

    def client(self):
        from dask.distributed import Client

        return Client(self.address, timeout=HANG_S)

    def wait(self, n: int) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=HANG_S)

    @staticmethod
    def kill(p: subprocess.Popen) -> None:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=30)

    def stop(self) -> None:
        for p in self.procs:
            self.kill(p)


def deployer(tmp_path_factory, request):
    """For a test module's `deploy` fixture: deploy(n_workers, env=None) -> a ready Deployment,
    stopped after the test whatever happens."""
    def make(n: int = 2, env: dict | None = None) -> Deployment:
        d = Deployment(tmp_path_factory.mktemp("dask"), env)
        request.addfinalizer(d.stop)
        for i in range(n):
            d.add_worker(f"w{i}")
        d.wait(n)
        return d
    return make
