"""Live sources of frames: the simulated stream, the Azure Kinect device, and agents with a known pose."""

from typing import TYPE_CHECKING

from dante.lazy import lazy_exports

if TYPE_CHECKING:  # the lazy exports as types for mypy; nothing is imported when the package loads
    from dante.live.agents import Agent, add_agents, load_agents
    from dante.live.kinect import KinectLive
    from dante.live.source import LiveSource
    from dante.live.sources import open_source

_WHERE = {
    "LiveSource": "source", "open_source": "sources",
    "Agent": "agents", "add_agents": "agents", "load_agents": "agents",
    "KinectLive": "kinect",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
