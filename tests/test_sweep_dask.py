"""fnnsmc-cg sweep on dask.distributed: a LocalCluster gives the local executor's CSV bit for bit."""
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.sim import sweep
from fnnsmc_cg.sim.sweep import SweepSpec, run_sweep

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (extra [distributed])")


@pytest.mark.slow
def test_dask_local_cluster_equals_local_executor(tmp_path):
    spec = SweepSpec(("fnnsmc",), runs=3, payload=(0.0, 5.0), seed=11, duration=0.5)
    local = run_sweep(spec, workers=1, out=tmp_path / "local", plot=False)
    # threads in this process: starts in well under a second (worker processes would each build the loop)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = run_sweep(spec, executor="dask", client=client, out=tmp_path / "dask", plot=False)
    assert on_dask.executor == "dask, the given client"
    assert (tmp_path / "dask" / "sweep.csv").read_text() == (tmp_path / "local" / "sweep.csv").read_text()
    assert on_dask.table == local.table


@pytest.mark.slow
def test_unreachable_scheduler_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep, "SCHEDULER_TIMEOUT", "0.5s")
    code = cli.main(["sweep", "--controller", "fnnsmc", "--runs", "2", "--executor", "dask",
                     "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "scheduler: cannot reach the dask scheduler 'tcp://127.0.0.1:9'" in err
