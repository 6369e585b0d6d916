"""Worked examples of using picksim from outside the package."""
