"""The tote simulator: PyBullet, polybags and their looks, the tote's filling, the two
cameras and the fused top-down observation, and data sets rendered from it."""
