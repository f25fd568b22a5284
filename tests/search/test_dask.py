"""The dask backend: a search whose evaluations run on a distributed.LocalCluster on loopback."""

import pytest
from distributed import Client, LocalCluster, get_task_stream
from search_helpers import outcome, write_search

from evoskill.cli import main
from evoskill.errors import SearchFileError
from evoskill.search import parallel, parse_search, with_overrides


def test_a_search_on_a_dask_cluster_matches_the_local_run(tmp_path):
    search = write_search(tmp_path, generations=3)
    local = tmp_path / "local"
    assert main(["run", str(search), "--out", str(local), "--quiet"]) == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        out = tmp_path / "dask"
        command = ["run", str(search), "--out", str(out), "--backend", "dask", "--scheduler", cluster.scheduler_address]
        with Client(cluster) as observer, get_task_stream(client=observer) as tasks:
            assert main([*command, "--quiet"]) == 0
        _, evaluations, *_ = outcome(out)
        evaluated = [t for t in tasks.data if t["key"].startswith("evaluate_guarded-")]
        assert len(evaluated) == len(evaluations) > 0  # every evaluation ran on the cluster
    assert outcome(out) == outcome(local)


def test_the_dask_backend_needs_a_scheduler(tmp_path, capsys):
    search = write_search(tmp_path)
    with pytest.raises(SearchFileError, match="--backend dask needs --scheduler"):
        with_overrides(parse_search(search), backend="dask")
    assert main(["run", str(search), "--out", str(tmp_path / "run"), "--backend", "dask"]) == 1
    assert "needs --scheduler" in capsys.readouterr().err and not (tmp_path / "run").exists()


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 1)
    search = write_search(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(search), "--out", str(out), "--backend", "dask", "--scheduler", "tcp://127.0.0.1:9"]) == 1
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err
