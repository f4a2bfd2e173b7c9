"""The command lines: `dante` (app/cli/dante.py) and `dante-viewer` (app/cli/viewer.py)."""
