"""Instance segmentation models and their inference; never imports picksim or pybullet."""

from segmentation.prediction import Prediction, SampleSet

__all__ = ["Prediction", "SampleSet"]
