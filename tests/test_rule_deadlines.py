"""The deadlines rule (:mod:`symbolic.outputs`): every remote wait has a deadline and ends in one
line (issue 25, item 7).  Network peers here are loopback listeners (127.0.0.1) of this test, each
bounded: a silent one, one that sends a 2^62-byte frame length, a scheduler without workers, and
workers that never finish a block."""
from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from fnnsmc_cg.sim import sweep
from fnnsmc_cg.sim.sweep import SweepSpec, run_sweep
from symbolic.errors import ConfigError

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (extra [distributed])")
ROOT = Path(__file__).resolve().parents[1]


class Listener:
    """A 127.0.0.1 TCP listener that accepts and then sends ``reply`` (nothing: silent) and holds the
    connection until closed; at most a few connections, accepted for at most 60 s."""

    def __init__(self, reply: bytes = b""):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.reply, self.conns, self.stop = reply, [], threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        t_end = time.monotonic() + 60
        while not self.stop.is_set() and time.monotonic() < t_end and len(self.conns) < 8:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.conns.append(conn)
            if self.reply:
                conn.sendall(self.reply)

    def close(self):
        self.stop.set()
        self.thread.join(2)
        for c in self.conns:
            c.close()
        self.sock.close()


def _sweep_cli(port: int, tmp_path, budget: float = 60.0):
    code = ("from fnnsmc_cg.sim import sweep; sweep.SCHEDULER_TIMEOUT = '1s'; sweep.CONNECT_GRACE = 1.0\n"
            "from fnnsmc_cg import cli\n"
            f"raise SystemExit(cli.main(['sweep', '--controller', 'pid', '--runs', '2', '--executor', 'dask', "
            f"'--scheduler', 'tcp://127.0.0.1:{port}', '--out', {str(tmp_path / 'o')!r}]))")
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, timeout=budget)
    return res, time.monotonic() - t0


@pytest.mark.slow
@pytest.mark.parametrize("reply, match", [
    (b"", "no dask scheduler answered at 'tcp://127.0.0.1:"),
    (struct.pack("<Q", 2 ** 62) * 4, "cannot reach the dask scheduler 'tcp://127.0.0.1:"),
], ids=["silent", "frame-of-2^62-bytes"])
def test_a_peer_that_is_not_a_scheduler_ends_in_one_line(reply, match, tmp_path):
    peer = Listener(reply)
    try:
        res, took = _sweep_cli(peer.port, tmp_path)
    finally:
        peer.close()
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr and match in res.stderr, res.stderr
    assert not (tmp_path / "o" / "sweep.csv").exists()


@pytest.mark.slow
def test_a_scheduler_without_workers_ends_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "WORKER_TIMEOUT", 0.5)
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        with pytest.raises(ConfigError, match=r"^scheduler: no dask worker joined dask, the given client within 0.5 s"):
            run_sweep(SweepSpec(("pid",), runs=2, duration=0.01), executor="dask", client=client,
                      out=tmp_path / "o", plot=False)
    assert not (tmp_path / "o" / "sweep.csv").exists()


def _never_done(*args):
    time.sleep(3.0)
    return []


@pytest.mark.slow
def test_a_block_that_never_finishes_ends_in_one_line(tmp_path, monkeypatch):
    """Workers that take the task but never answer (unreachable, stuck): the block's deadline, one
    line, no partial CSV."""
    monkeypatch.setattr(sweep, "BLOCK_TIMEOUT", 0.5)
    monkeypatch.setattr(sweep, "run_block", _never_done)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with pytest.raises(ConfigError, match=r"^dask: the block of runs 0\.\.1 of pid was not done within 0.5 s"):
            run_sweep(SweepSpec(("pid",), runs=2, duration=0.01), executor="dask", client=client,
                      out=tmp_path / "o", plot=False)
    assert not (tmp_path / "o").exists()             # nothing of its own, not even the directory it made
