"""A plug-in segmenter whose process dies once: the ground truth, but the first predict
after `--weights MARKER` names an existing file deletes it and exits the worker."""

import os

from picksim.bench.segmenter import OracleSegmenter


class DyingOnce(OracleSegmenter):
    def __init__(self, marker: str | None) -> None:
        self.marker = marker

    def predict(self, observation):
        if self.marker and os.path.exists(self.marker):
            os.remove(self.marker)
            os._exit(1)
        return super().predict(observation)


def make(spec):
    return DyingOnce(spec.weights)


def check_a_death_is_one_error_and_the_rerun_resumes(tmp_path, scene_config, backend, words):
    """Run with this segmenter on two workers: the death ends the run with one usage error
    (matching `words`), and the rerun resumes to the records of a clean run, none twice."""
    import pytest

    from picksim.bench.harness import RunSpec, run
    from picksim.bench.results import read_records
    from picksim.errors import UsageError

    def steps(folder):
        records, _ = read_records(folder / "records.jsonl")
        return [{k: v for k, v in r.items() if k != "timings"} for r in records]

    marker = tmp_path / "die-once"
    marker.write_text("")
    spec = RunSpec(model="dying_segmenter:make", weights=str(marker), grasps=12, seed=4)
    with pytest.raises(UsageError, match=words):
        run(spec, tmp_path / "run", workers=2, scene_config=scene_config, progress=False,
            backend=backend)
    assert not marker.exists()
    run(spec, tmp_path / "run", workers=2, scene_config=scene_config, progress=False,
        backend=backend)
    run(spec, tmp_path / "clean", workers=1, scene_config=scene_config, progress=False)
    resumed = steps(tmp_path / "run")
    assert resumed == steps(tmp_path / "clean")
    assert len({(r["episode"], r["step"]) for r in resumed}) == len(resumed)
