"""Lab-only code: what the experiment scripts share and the product does not need (the
protocol's data sets and checkpoints opened with a usage error, the seams between bags,
a data set's joined packs rebuilt from their seeds). Scripts run as `python
experiments/NAME.py` import it as `lab`; the tests find it through pytest's pythonpath."""
