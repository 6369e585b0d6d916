"""The Ray backend gives the files and records of the local one; its failures are one line."""

import functools
import ipaddress
import os
from pathlib import Path

import pytest
from dying_segmenter import check_a_death_is_one_error_and_the_rerun_resumes
from slow_task import expected, wait_for_a_later_task

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import read_records
from picksim.errors import UsageError
from picksim.sim.dataset import generate
from picksim.workers import Backend, ordered_map, start_local_ray

ray = pytest.importorskip("ray")
RAY = Backend("ray")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray instance with two CPUs for the module (the backend keeps a running
    instance, as it would a cluster)."""
    start_local_ray(2)
    yield
    ray.shutdown()


def listening_addresses(pids):
    """The local addresses the given processes listen on (TCP), read from /proc."""
    inodes = set()
    for pid in pids:
        fd_dir = Path(f"/proc/{pid}/fd")
        for fd in fd_dir.iterdir() if fd_dir.is_dir() else ():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    addresses = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                addresses.append(fields[1].rsplit(":", 1)[0])
    return addresses


def command_lines():
    """(pid, command line) of every process still there to be read."""
    for path in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            yield int(path.parent.name), path.read_bytes()
        except OSError:  # ended meanwhile
            continue


def is_loopback(hex_address):
    """/proc/net's address in hex: IPv4 little-endian, IPv6 four little-endian words."""
    raw = bytes.fromhex(hex_address)
    if len(raw) == 4:
        return ipaddress.IPv4Address(raw[::-1]).is_loopback
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
    ip = ipaddress.IPv6Address(words)
    return ip.is_loopback or (ip.ipv4_mapped is not None and ip.ipv4_mapped.is_loopback)


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads Linux's /proc")
def test_a_local_ray_listens_on_loopback_only():
    """The head's GCS, raylet and workers: every listening socket on 127.0.0.1."""
    @ray.remote
    def pid():
        return os.getpid()

    workers = set(ray.get([pid.remote() for _ in range(4)]))
    servers = [pid for pid, cmdline in command_lines()
               if any(n in cmdline for n in (b"gcs_server", b"raylet"))]
    addresses = listening_addresses({os.getpid(), *workers, *servers})
    assert len(servers) >= 2 and len(addresses) >= 3  # the gcs, the raylet and a worker
    assert [a for a in addresses if not is_loopback(a)] == []


def test_the_loopback_check_tells_addresses_apart():
    assert is_loopback("0100007F") and not is_loopback("00000000")
    assert not is_loopback("0202000A")  # 10.0.2.2
    assert is_loopback("0000000000000000FFFF00000100007F")  # ::ffff:127.0.0.1
    assert not is_loopback("00000000000000000000000000000000")  # ::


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


def test_a_slow_task_on_one_actor_does_not_hold_back_the_tasks_after_it(tmp_path):
    """Task 7 waits for task 13's marker: dealt in turn to two actors, both fall to the
    second, task 13 behind task 7."""
    work = functools.partial(wait_for_a_later_task, tmp_path / "marker", 13)
    assert list(ordered_map(work, range(16), print, (), workers=2, backend=RAY)) == expected(16)


def test_an_unreachable_address_and_a_missing_ray_are_usage_errors(tmp_path, monkeypatch):
    with pytest.raises(UsageError, match="cannot reach Ray at 127.0.0.1:1"):
        run(RunSpec(grasps=1), tmp_path / "a", backend=Backend("ray", "127.0.0.1:1"))
    assert not (tmp_path / "a").exists()  # refused before the folder was claimed
    with pytest.raises(UsageError, match="needs --backend ray"):
        Backend("local", "127.0.0.1:1").validate()
    monkeypatch.setattr("importlib.util.find_spec", lambda name: None)
    with pytest.raises(UsageError, match=r"pip install 'picksim\[ray\]'"):
        RAY.validate()
