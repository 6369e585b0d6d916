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
