"""What the page knows and does without viser: sessions and actions, playback, background work, scores,
pictures for `dante render`. Nothing here imports viser, app.page or app.cli."""
