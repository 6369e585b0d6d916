import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from dying_segmenter import check_a_death_is_one_error_and_the_rerun_resumes

from picksim.bench.harness import RunSpec, run
from picksim.bench.registry import WEIGHTS_DIR
from picksim.bench.results import compare, summarize
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.protocol import PROTOCOL_VERSION
from picksim.workers import LOCAL
from segmentation.checkpoint import load, save


def strip(records):
    return [{k: v for k, v in r.items() if k != "timings"} for r in records]


def records_of(folder):
    return [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory, small_config):
    out = tmp_path_factory.mktemp("run")
    summary = run(RunSpec(grasps=8, seed=3), out, workers=1, scene_config=small_config,
                  progress=False)
    return out, summary


def test_summary_fields_and_records(baseline):
    out, summary = baseline
    for key in ("model", "attempts", "double_picks", "dpr", "dpr_ci95", "misses",
                "mean_sealed_cups", "seed", "config"):
        assert key in summary
    records = records_of(out)
    assert len(records) == summary["attempts"] >= 8
    assert records[-1]["final"] and {"episode", "step", "scene_seed", "grasp", "outcome",
                                     "sealed_cups", "timings"} <= set(records[0])
    assert json.loads((out / "summary.json").read_text())["attempts"] == summary["attempts"]


def test_resume_after_a_killed_run_loses_and_duplicates_nothing(baseline, tmp_path, small_config):
    out, _ = baseline
    lines = (out / "records.jsonl").read_text().splitlines()
    first_final = next(i for i, line in enumerate(lines) if json.loads(line)["final"])
    (tmp_path / "run.json").write_text((out / "run.json").read_text())
    # Killed mid-episode: the first episode finished, half of the next one and a torn line.
    kept = lines[:first_final + 1] + lines[first_final + 1:first_final + 2]
    (tmp_path / "records.jsonl").write_text("\n".join(kept) + "\n" + lines[-1][:30])
    run(RunSpec(grasps=8, seed=3), tmp_path, workers=1, scene_config=small_config, progress=False)
    assert strip(records_of(tmp_path)) == strip(records_of(out))


@pytest.mark.slow
def test_one_and_two_workers_give_the_same_records(baseline, tmp_path, small_config):
    out, _ = baseline
    run(RunSpec(grasps=8, seed=3), tmp_path, workers=2, scene_config=small_config, progress=False)
    assert strip(records_of(tmp_path)) == strip(records_of(out))


def test_a_finished_run_resumed_starts_no_workers(baseline, tmp_path, small_config,
                                                  monkeypatch):
    import shutil

    import picksim.bench.harness as harness
    out, summary = baseline
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)

    def no_pool(*args, **kwargs):
        raise AssertionError("a finished run started workers")
    monkeypatch.setattr(harness, "WorkerPool", no_pool)
    again = run(RunSpec(grasps=8, seed=3), copy, workers=2, scene_config=small_config,
                progress=False)
    assert again["double_picks"] == summary["double_picks"]
    assert again["attempts"] == summary["attempts"]
    with pytest.raises(AssertionError, match="started workers"):  # more grasps: work to do
        run(RunSpec(grasps=summary["attempts"] + 1, seed=3), copy, workers=2,
            scene_config=small_config, progress=False)


def test_other_settings_in_the_same_folder_are_refused(baseline, small_config):
    out, _ = baseline
    before = (out / "records.jsonl").read_text()
    with pytest.raises(UsageError, match="other settings"):
        run(RunSpec(grasps=8, seed=4), out, workers=1, scene_config=small_config, progress=False)
    assert (out / "records.jsonl").read_text() == before


def test_compare_marks_and_tests(baseline, tmp_path):
    out, _ = baseline
    text = compare([out, out])
    assert "Fisher p = 1.0000" in text and text.count("| oracle |") == 2
    assert "]* |" not in text  # a run against itself is not marked

    def with_counts(name, doubles, attempts):
        folder = tmp_path / name
        shutil.copytree(out, folder)
        summary = json.loads((folder / "summary.json").read_text())
        summary.update(model=name, double_picks=doubles, attempts=attempts,
                       dpr=doubles / attempts)
        (folder / "summary.json").write_text(json.dumps(summary))
        return folder

    text = compare([with_counts("few", 1, 500), with_counts("many", 30, 500),
                    with_counts("same", 2, 500)])
    assert "| many | 500 | 6.00 % " in text and text.count("]* |") == 1
    assert "many vs few: Fisher p = 0.0000" in text


def test_runs_of_two_protocol_versions_need_the_override(baseline, tmp_path):
    out, _ = baseline
    older = tmp_path / "older"
    older.mkdir()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["protocol"] == PROTOCOL_VERSION
    (older / "summary.json").write_text(json.dumps({**summary, "protocol": "1.0"}))
    (older / "records.jsonl").write_text((out / "records.jsonl").read_text())
    with pytest.raises(UsageError, match="different protocol versions"):
        compare([out, older])
    assert "WARNING: protocol versions differ" in compare([out, older],
                                                         allow_protocol_mismatch=True)


SHIPPED_LATENT = Path(__file__).resolve().parents[1] / "assets" / "weights" / "latent.pt"


def picksim(*args):
    return subprocess.run([sys.executable, "-m", "picksim.cli", *args], capture_output=True,
                          text=True)


@pytest.mark.parametrize("args, words", [
    (["--model", "latent", "--p", "0"], "--p must lie in (0, 1]"),
    (["--model", "latent", "--p", "1.5"], "--p must lie in (0, 1]"),
    (["--model", "mrcnn"], "unknown model 'mrcnn'"),
    (["--model", "maskrcnn", "--weights", "LATENT"], "holds a latent model, not maskrcnn"),
    (["--model", "latent", "--weights", "/no/such.pt"], "/no/such.pt does not exist"),
    (["--model", "latent", "--weights", "CORRUPT"], "cannot load"),
    (["--model", "oracle", "--grasps", "-3"], "--grasps must be at least 1"),
    (["--model", "latent", "--samples", "0"], "--samples must be at least 1"),
    (["--model", "oracle", "--erode", "-1"], "--erode must be non-negative"),
    (["--model", "oracle", "--workers", "0", "--out", "OUT"], "--workers must be at least 1"),
    (["--model", "oracle", "--out", "FILE/run"], "cannot create output folder"),
])
def test_bad_run_arguments_are_one_line_and_exit_2(tmp_path, args, words):
    (tmp_path / "FILE").write_text("x")
    (tmp_path / "CORRUPT").write_bytes(b"not a checkpoint")
    args = [a.replace("OUT", str(tmp_path / "out")).replace("FILE", str(tmp_path / "FILE"))
            .replace("CORRUPT", str(tmp_path / "CORRUPT")).replace("LATENT", str(SHIPPED_LATENT))
            for a in args]
    result = picksim("run", *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("picksim: error:") and words in lines[0]


@pytest.mark.parametrize("workers", ["1", "2"])
def test_bad_weights_fail_in_the_workers_check_before_the_folder_is_made(tmp_path, workers):
    (tmp_path / "CORRUPT").write_bytes(b"not a checkpoint")
    out = tmp_path / "out"
    result = picksim("run", "--model", "maskrcnn", "--weights", str(tmp_path / "CORRUPT"),
                     "--workers", workers, "--out", str(out))
    assert result.returncode == 2 and "cannot load --weights" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_compare_of_a_folder_that_is_no_run(tmp_path):
    result = picksim("compare", str(tmp_path))
    assert result.returncode == 2 and "no readable summary.json" in result.stderr


def test_grasp_truth_names_the_bags_under_a_merged_mask_and_its_cups():
    import numpy as np

    from picksim.bench.diagnosis import grasp_truth
    from picksim.robot.gripper import CUPS, Grasp
    from picksim.sim.fusion import TopDownGrid
    from picksim.sim.observation import Observation

    grid = TopDownGrid.from_config(SceneConfig())
    ids = np.zeros((grid.rows, grid.cols), np.int32)
    ids[40:120, 40:120], ids[40:120, 120:200] = 1, 2  # flush along column 120
    obs = Observation(color=np.zeros((*ids.shape, 3), np.uint8),
                      height=np.zeros(ids.shape, np.float32), instances=ids,
                      observed=np.ones(ids.shape, bool), cameras=(), grid=grid)
    x, y = grid.pixel_to_tote(np.array(80.0), np.array(120.0))  # centred on the seam
    grasp = Grasp(x=float(x), y=float(y), yaw=0.0, cups=(True,) * CUPS)
    truth = grasp_truth(obs, ids > 0, grasp)
    assert truth["mask_bags"] == [1, 2]
    assert truth["cup_bags"] == [1, 1, 1, -1, -1, -1, 2, 2, 2]  # columns left, seam, right
    assert grasp_truth(obs, ids == 1, grasp)["mask_bags"] == [1]


def test_conversion_counts_merged_grasps_that_became_double_picks():
    from picksim.bench.diagnosis import conversion

    def record(mask_bags, cup_bags, outcome, circle):
        return {"outcome": outcome, "truth": {"circle": circle, "mask_bags": mask_bags,
                                              "cup_bags": cup_bags}}
    records = [record([1, 2], [1, 1, 0, 2, 2, 0, 0, 0, 0], "double", [100, 10]),
               record([1, 2], [1, 1, 0, 0, 0, 0, 0, 0, 0], "single", [100, 0]),
               record([3], [3] * 9, "double", [200, 0]),
               {"outcome": "miss", "truth": {"circle": [0, 0]}}]
    found = conversion(records)
    assert found["planned_on_merge"] == 2 and found["merge_cups_on_two_bags"] == 1
    assert found["merge_cups_on_two_bags_double"] == 1
    assert found["circle_dpr"] == 10 / 400 and found["circle_counts"] == [400, 10]


@pytest.mark.slow
def test_a_run_folder_of_one_weight_file_refuses_another_of_the_same_name(tmp_path,
                                                                        small_config):
    weights = tmp_path / "maskrcnn.pt"
    shutil.copy(WEIGHTS_DIR / "maskrcnn.pt", weights)
    spec = RunSpec(model="maskrcnn", weights=str(weights), grasps=1)
    run(spec, tmp_path / "run", scene_config=small_config, progress=False)
    model, config, _ = load(weights, "maskrcnn")
    save(weights, "maskrcnn", config, model, {"retrained": True}, half=True)  # new bytes
    with pytest.raises(UsageError, match="other settings"):
        run(spec, tmp_path / "run", scene_config=small_config, progress=False)


@pytest.mark.slow
def test_a_local_worker_dying_mid_run_is_one_error_and_the_rerun_resumes(
        tmp_path, small_config):
    check_a_death_is_one_error_and_the_rerun_resumes(tmp_path, small_config, LOCAL,
                                                     "a worker process died")


def test_refusals_count_as_attempts_but_not_as_grasps_that_opened_a_cup():
    def record(outcome, failure=None):
        return {"episode": 0, "outcome": outcome, "failure": failure, "timings": {},
                "lifted": [1, 2] if outcome == "double" else [1] if outcome == "single" else [],
                "sealed_cups": 0 if outcome == "miss" else 6, "grasp": None, "truth": {}}
    records = ([record("double")] + [record("single")] * 5 + [record("miss", "no_open_cup")] * 4
               + [record("miss", "no_seal")])
    row = summarize(records, "m", seed=0, config={})
    assert row["attempts"] == 11 and row["dpr"] == pytest.approx(1 / 11)
    assert row["grasps_with_open_cups"] == 7 and row["dpr_per_open_grasp"] == pytest.approx(1 / 7)


@pytest.mark.slow
def test_a_leaky_cells_records_do_not_depend_on_the_worker_count(tmp_path, small_config):
    from picksim.robot.cell import CellConfig
    from picksim.robot.seal import Leaks
    leaky = CellConfig(leaks=Leaks(film_crease_density=9.0, edge_leak_length=0.0135))
    for workers in (1, 2):
        run(RunSpec(model="oracle", grasps=8, seed=4), tmp_path / str(workers), workers=workers,
            scene_config=small_config, progress=False, cell_config=leaky)
    one, two = records_of(tmp_path / "1"), records_of(tmp_path / "2")
    assert strip(one) == strip(two)
    assert {c["reason"] for r in one for c in r["cups"]} & {"crease", "edge"}
