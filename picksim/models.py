"""The names a run may give to --model and --mode (kept free of heavy imports: the CLI's
parser reads them before anything is loaded)."""

MODELS = ("oracle", "maskrcnn", "latent", "oracle-merge", "oracle-bleed", "oracle-split")
MODES = ("confidence", "mean", "union")
