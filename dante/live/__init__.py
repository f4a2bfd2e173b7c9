"""Live sources of frames: the simulated stream, the Azure Kinect device, and agents with a known pose."""

from dante.lazy import lazy_exports

_WHERE = {
    "LiveSource": "source", "open_source": "sources",
    "Agent": "agents", "add_agents": "agents", "load_agents": "agents",
    "KinectLive": "kinect",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
