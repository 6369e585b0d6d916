"""picksim: a simulated apparel-picking benchmark for uncertainty-aware instance segmentation."""

__version__ = "0.1.0"
