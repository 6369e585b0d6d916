"""The Ray backend gives the files and records of the local one; its failures are one line."""


import pytest
from dying_segmenter import check_a_death_is_one_error_and_the_rerun_resumes

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import read_records
from picksim.errors import UsageError
from picksim.sim.dataset import generate
from picksim.workers import Backend

ray = pytest.importorskip("ray")
RAY = Backend("ray")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray instance with two CPUs for the module (the backend keeps a running
    instance, as it would a cluster)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield
    ray.shutdown()


def files(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def without_timings(path):
    records, _ = read_records(path)
    return [{k: v for k, v in r.items() if k != "timings"} for r in records]


@pytest.mark.slow
def test_generate_on_ray_writes_the_local_backends_bytes(tmp_path, small_config):
    generate(tmp_path / "local", 4, None, 7, small_config, workers=2, progress=False)
    generate(tmp_path / "ray", 4, None, 7, small_config, workers=2, progress=False, backend=RAY)
    assert files(tmp_path / "local") == files(tmp_path / "ray")


@pytest.mark.slow
def test_a_run_on_ray_records_what_the_local_backend_records(tmp_path, small_config):
    spec = RunSpec(model="oracle", grasps=10, seed=4)
    run(spec, tmp_path / "local", workers=2, scene_config=small_config, progress=False)
    run(spec, tmp_path / "ray", workers=2, scene_config=small_config, progress=False, backend=RAY)
    local = without_timings(tmp_path / "local" / "records.jsonl")
    assert local == without_timings(tmp_path / "ray" / "records.jsonl") and len(local) >= 10


@pytest.mark.slow
def test_a_worker_dying_mid_run_is_one_error_and_the_rerun_resumes_without_duplicates(
        tmp_path, small_config):
    check_a_death_is_one_error_and_the_rerun_resumes(tmp_path, small_config, RAY,
                                                     "a Ray worker died")


def test_an_unreachable_address_and_a_missing_ray_are_usage_errors(tmp_path, monkeypatch):
    with pytest.raises(UsageError, match="cannot reach Ray at 127.0.0.1:1"):
        run(RunSpec(grasps=1), tmp_path / "a", backend=Backend("ray", "127.0.0.1:1"))
    assert not (tmp_path / "a").exists()  # refused before the folder was claimed
    with pytest.raises(UsageError, match="needs --backend ray"):
        Backend("local", "127.0.0.1:1").validate()
    monkeypatch.setattr("importlib.util.find_spec", lambda name: None)
    with pytest.raises(UsageError, match=r"pip install 'picksim\[ray\]'"):
        RAY.validate()
