"""picksim: a simulated apparel-picking benchmark for uncertainty-aware instance segmentation."""

import gymnasium

__version__ = "0.1.0"

if "picksim/TotePick-v0" not in gymnasium.registry:
    gymnasium.register(id="picksim/TotePick-v0", entry_point="picksim.bench.env:TotePickEnv",
                       max_episode_steps=30)
