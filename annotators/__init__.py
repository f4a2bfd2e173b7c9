"""Pluggable sources of group labels for a frame."""
