"""Social agents with a known pose (a robot), added to every frame as one more person."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dante.data.fileio import read_text
from dante.errors import DataFormatError, InputError
from dante.frames import Frame


@dataclass(frozen=True)
class Agent:
    id: str
    x: float  # metres
    y: float
    theta: float  # radians: the direction the agent faces

    @classmethod
    def parse(cls, text: str, default_id: str = "robot") -> "Agent":
        """From 'x,y,theta_degrees[,id]'."""
        parts = [p.strip() for p in text.split(",")]
        try:
            x, y, theta = (float(v) for v in parts[:3])
        except ValueError:
            raise InputError(f"expected 'x,y,theta_degrees[,id]' for an agent, found {text!r}") from None
        if len(parts) not in (3, 4) or not all(map(math.isfinite, (x, y, theta))):
            raise InputError(f"expected 'x,y,theta_degrees[,id]' for an agent, found {text!r}")
        return cls(parts[3] if len(parts) == 4 and parts[3] else default_id, x, y, math.radians(theta))


def load_agents(path: str | Path) -> list[Agent]:
    """Agents from a JSON list of {"id", "x", "y", "theta_degrees"}."""
    path = Path(path)
    try:
        items = json.loads(read_text(path))
        return [Agent(str(a["id"]), float(a["x"]), float(a["y"]), math.radians(float(a["theta_degrees"])))
                for a in items]
    except json.JSONDecodeError as e:
        raise DataFormatError(path, e.lineno, f"expected a JSON list of agents ({e.msg})") from None
    except (KeyError, TypeError, ValueError) as e:
        raise DataFormatError(path, 0, 'expected a list of {"id", "x", "y", "theta_degrees"} '
                                       f"({e.__class__.__name__}: {e})") from None


def add_agents(frame: Frame, agents: Sequence[Agent]) -> Frame:
    """The frame with the agents appended (alone in its labels, if it has labels)."""
    agents = [a for a in agents if a.id not in frame.ids]
    if not agents:
        return frame
    n_angles = frame.angles.shape[1]
    positions = np.r_[frame.positions, [[a.x, a.y] for a in agents]]
    angles = np.r_[frame.angles, [[a.theta] * n_angles for a in agents]]
    groups = None if frame.groups is None else tuple(frame.groups) + tuple((a.id,) for a in agents)
    velocity = None if frame.velocity is None else np.r_[frame.velocity, np.zeros((len(agents), 2))]
    return Frame(frame.key, frame.time, frame.ids + tuple(a.id for a in agents), positions, angles, groups, velocity)
