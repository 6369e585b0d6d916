"""The benchmark: models behind one segmenter interface, episodes and runs, results and
their statistics, the calibration sheet, the CI regression, reports, and the gym env."""
