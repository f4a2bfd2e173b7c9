"""The page: what draws with viser (the scene, the panels, the tabs) and serves it safely."""
