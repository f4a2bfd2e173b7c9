"""Synthetic scenes: a seeded simulation of people forming, keeping and leaving conversational groups.

Every group is an F-formation: an o-space centre with its members standing on a circle around it,
facing it. Pairs stand vis-a-vis, in an L or side by side; 3 to 8 people stand in a ring. Others stand
alone or walk past. Over time groups drift, people leave and join, alone people pair up. The ground
truth comes from the simulation: a person counts as a group member once they have reached their place.

``generate(SyntheticConfig(...))`` gives a Dataset; ``SceneSimulator(config).step()`` gives one frame
after another for as long as wanted (a simulated live stream).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dante.errors import InputError
from dante.frames import Dataset, Frame, as_groups, wrap_angle

PAIR_KINDS = ("vis-a-vis", "L-shape", "side-by-side")
ANGLE_NAMES = ("head", "body")  # every simulated person has both
MEMBER, ALONE, WALKER, TRANSIT = range(4)
VERSION = 2  # of the simulation: raised when one seed gives another scene (2: vectorised, random draws reordered)


@dataclass
class SyntheticConfig:
    people: int = 24  # crowd size, constant over the sequence
    frames: int = 300  # frames that `generate` produces
    fps: float = 1.0  # frames per second of simulated time
    seed: int = 0  # everything follows from the seed
    alone_fraction: float = 0.15  # share of people who start alone
    walker_fraction: float = 0.08  # share of people walking past
    max_group: int = 8  # largest group size
    density: float = 0.2  # people per square metre of floor; sets the size of the room
    position_noise: float = 0.04  # metres, observation noise per frame
    head_noise: float = 0.12  # radians, observation noise of the head angle
    body_noise: float = 0.08  # radians, observation noise of the body angle
    change_rate: float = 0.01  # per person per second: chance to leave a group or to join one
    walk_speed: float = 1.1  # metres per second of walkers and people changing group
    step_speed: float = 0.6  # metres per second of people taking their place in a group

    @classmethod
    def parse(cls, spec: str, defaults: dict | None = None) -> "SyntheticConfig":
        """A config from ``synthetic`` or ``synthetic:people=200,frames=50,seed=3``; keys not given take
        `defaults`, else the defaults above."""
        name, _, options = spec.partition(":")
        if name != "synthetic":
            raise InputError(f"expected 'synthetic[:key=value,...]', found {spec!r}")
        config = cls(**(defaults or {}))
        types = {f.name: f.type for f in dataclasses.fields(cls)}
        for item in filter(None, options.split(",")):
            key, _, value = item.partition("=")
            if key not in types or not value:
                raise InputError(f"expected key=value with a key among {', '.join(types)}, found {item!r}")
            cast = int if types[key] in (int, "int") else float
            try:
                setattr(config, key, cast(value))
            except ValueError:
                raise InputError(f"expected a number for {key!r}, found {value!r}") from None
        if config.people < 0 or config.frames < 1 or config.fps <= 0:
            raise InputError("expected people >= 0, frames >= 1 and fps > 0")
        config.check_fits(spec)
        return config

    BYTES_PER_FRAME, BYTES_PER_PERSON = 600, 120  # a frame in memory, measured (tracemalloc, 24 and 200 people)

    def memory_estimate(self) -> int:
        """Bytes the generated frames take in memory (about)."""
        return self.frames * (self.BYTES_PER_FRAME + self.BYTES_PER_PERSON * self.people)

    def check_fits(self, spec: str = "synthetic") -> None:
        """Refuse a scene whose frames would take more than half of this machine's memory."""
        try:
            memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            return
        need = self.memory_estimate()
        if need > memory / 2:
            most = int(memory / 2 / (self.BYTES_PER_FRAME + self.BYTES_PER_PERSON * self.people))
            raise InputError(f"{spec}: {self.frames:,} frames of {self.people} people would take about "
                             f"{need / 1e9:,.1f} GB, more than half of this machine's {memory / 1e9:.0f} GB; ask for "
                             f"at most {most:,} frames (or fewer people)")

    def describe(self) -> str:
        fields_ = ",".join(f"{f.name}={getattr(self, f.name)}" for f in dataclasses.fields(self))
        return f"synthetic:{fields_}"


def ring_radius(size: int) -> float:
    """O-space radius for `size` people standing about 0.75 m apart around it."""
    return max(0.6, size * 0.75 / (2 * math.pi))


@dataclass(eq=False)
class Formation:
    """One F-formation: members (person indices) at slot angles around an o-space centre."""

    centre: np.ndarray  # (2,)
    members: list[int]
    kind: str
    phase: float  # orientation of the layout, radians
    slots: dict[int, float] = field(default_factory=dict)  # person -> angle of their place around the centre
    drift: np.ndarray = field(default_factory=lambda: np.zeros(2))  # metres per second
    speaker: int = -1  # the member the others look at

    @property
    def radius(self) -> float:
        return ring_radius(len(self.members))

    def place(self, person: int) -> np.ndarray:
        a = self.slots[person]
        return self.centre + self.radius * np.array([math.cos(a), math.sin(a)])


def _slot_angles(kind: str, phase: float, size: int, rng: np.random.Generator) -> list[float]:
    if kind == "vis-a-vis":
        return [phase, phase + math.pi]
    if kind == "L-shape":
        return [phase, phase + math.pi / 2]
    if kind == "side-by-side":
        return [phase - 0.5, phase + 0.5]
    spacing = 2 * math.pi / size
    jitter = rng.uniform(-0.15, 0.15, size) * spacing  # neighbours stay at least 70% of a spacing apart
    return [phase + spacing * k + jitter[k] for k in range(size)]


class SceneSimulator:
    """The people of a room, moved one time step at a time."""

    def __init__(self, config: SyntheticConfig):
        self.config = c = config
        self.rng = np.random.default_rng(c.seed)
        self.dt = 1.0 / c.fps
        self.side = math.sqrt(max(c.people, 1) / c.density)
        n = c.people
        self.ids = tuple(f"P{k + 1:0{max(3, len(str(n)))}d}" for k in range(n))
        self.pos = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self.body = self.rng.uniform(-math.pi, math.pi, n)
        self.head = self.body.copy()
        self.role = np.full(n, ALONE)
        self.arrived = np.zeros(n, bool)
        self.spot = np.zeros((n, 2))  # where alone people stand and people in transit go
        self.formation_of: dict[int, Formation] = {}
        self.formations: list[Formation] = []
        self.step_index = 0
        self._populate()

    # -- set-up ---------------------------------------------------------------------------------

    def _group_sizes(self, n: int) -> list[int]:
        sizes = np.arange(2, self.config.max_group + 1)
        weights = 1.0 / (sizes - 0.5) ** 1.3
        out = []
        while n >= 2:
            k = int(self.rng.choice(sizes, p=weights / weights.sum()))
            k = min(k, n) if n - k != 1 else k - 1 if k > 2 else k
            out.append(k)
            n -= k
        return out

    def _populate(self) -> None:
        c, n = self.config, self.config.people
        order = self.rng.permutation(n)
        n_walk = int(round(c.walker_fraction * n))
        n_alone = int(round(c.alone_fraction * n))
        walkers, alone, rest = order[:n_walk], order[n_walk:n_walk + n_alone], list(order[n_walk + n_alone:])
        for size in self._group_sizes(len(rest)):
            members, rest = [int(p) for p in rest[:size]], rest[size:]
            f = self._new_formation(members, self._free_spot(ring_radius(size)))
            for p in members:
                self.pos[p] = f.place(p)
                self.body[p] = self.head[p] = self._facing(p, f)
                self.arrived[p] = True
        for p in [int(p) for p in alone] + [int(p) for p in rest]:
            self.role[p] = ALONE
            self.spot[p] = self.pos[p] = self._free_spot(0.4)
        for p in walkers:
            self.pos[p] = self.rng.uniform(0, self.side, 2)
            self._start_walking(int(p), self.rng.uniform(0, self.side, 2))

    def _new_formation(self, members: list[int], centre: np.ndarray) -> Formation:
        kind = str(self.rng.choice(PAIR_KINDS)) if len(members) == 2 else "ring"
        f = Formation(np.array(centre, float), list(members), kind, float(self.rng.uniform(-math.pi, math.pi)))
        f.drift = self.rng.normal(0, 0.02, 2)
        self.formations.append(f)
        for p in members:
            self.role[p] = MEMBER
            self.formation_of[p] = f
        self._assign_slots(f, fresh=True)
        return f

    def _assign_slots(self, f: Formation, fresh: bool = False) -> None:
        """Slots for the current members; existing members keep their order around the centre."""
        size = len(f.members)
        if not fresh:
            if size == 2 and f.kind == "ring":
                f.kind = str(self.rng.choice(PAIR_KINDS))
            elif size > 2:
                f.kind = "ring"
            around = [math.atan2(*(self.pos[p] - f.centre)[::-1]) for p in f.members]
            f.members = [p for _, p in sorted(zip(around, f.members))]
            f.phase = min(around) if around else f.phase
        angles = _slot_angles(f.kind, f.phase, size, self.rng)
        f.slots = dict(zip(f.members, angles))

    def _free_spot(self, radius: float) -> np.ndarray:
        """A point of the room at least a metre clear of every formation and alone person."""
        best: np.ndarray | None = None
        best_gap = -np.inf
        alone = np.flatnonzero(self.role == ALONE)
        anchors = np.array([f.centre for f in self.formations] + list(self.spot[alone])).reshape(-1, 2)
        reach = np.array([f.radius + 0.6 for f in self.formations] + [0.4] * len(alone)) + radius
        margin = min(radius + 0.3, self.side / 2)
        for _ in range(60):
            point = self.rng.uniform(margin, self.side - margin, 2)
            gap = float((np.linalg.norm(anchors - point, axis=1) - reach).min()) if len(anchors) else np.inf
            if gap > 1.0:
                return point
            if gap > best_gap:
                best, best_gap = point, gap
        return point if best is None else best

    def _facing(self, p: int, f: Formation) -> float:
        d = f.centre - self.pos[p]
        return math.atan2(d[1], d[0])

    def _start_walking(self, p: int, target: np.ndarray) -> None:
        self.role[p] = WALKER
        self.spot[p] = target

    # -- events -----------------------------------------------------------------------------------

    def _leave(self, p: int) -> None:
        f = self.formation_of.pop(p)
        f.members.remove(p)
        self.arrived[p] = False
        if len(f.members) == 1:
            last = f.members[0]
            self.formation_of.pop(last)
            self.role[last], self.spot[last], self.arrived[last] = ALONE, self.pos[last].copy(), False
            self.formations.remove(f)
        else:
            self._assign_slots(f)
        joinable = [g for g in self.formations if len(g.members) < self.config.max_group]
        if joinable and self.rng.random() < 0.6:
            self._join(p, joinable[int(self.rng.integers(len(joinable)))])
        else:
            self.role[p], self.spot[p] = TRANSIT, self._free_spot(0.4)

    def _join(self, p: int, f: Formation) -> None:
        f.members.append(p)
        self.formation_of[p] = f
        self.role[p], self.arrived[p] = MEMBER, False
        self._assign_slots(f)

    def _events(self) -> None:
        """Each person in a random order leaves, joins or sets off with chance change_rate per second (three
        times that for people alone); one draw per person, decided against their role when their turn comes."""
        rate = self.config.change_rate * self.dt
        order = self.rng.permutation(self.config.people)
        draws = self.rng.random(self.config.people)
        maybe = draws < 3 * rate  # the rest change nothing whatever their role
        for p, draw in zip(order[maybe].tolist(), draws[maybe].tolist()):
            if draw >= rate * (3 if self.role[p] == ALONE else 1):
                continue
            if self.role[p] == MEMBER and self.arrived[p]:
                self._leave(p)
            elif self.role[p] == ALONE:
                self._alone_decides(p)
            elif self.role[p] == WALKER and self.rng.random() < 0.3:
                self.role[p], self.spot[p] = TRANSIT, self._free_spot(0.4)

    def _alone_decides(self, p: int) -> None:
        alone = [q for q in np.flatnonzero(self.role == ALONE) if q != p]
        joinable = [g for g in self.formations if len(g.members) < self.config.max_group]
        choice = self.rng.random()
        if alone and choice < 0.4:
            q = int(min(alone, key=lambda q: np.linalg.norm(self.pos[q] - self.pos[p])))
            self._new_formation([p, q], self._free_spot(ring_radius(2)))
            self.arrived[[p, q]] = False
        elif joinable and choice < 0.8:
            near = sorted(joinable, key=lambda g: np.linalg.norm(g.centre - self.pos[p]))[:3]
            self._join(p, near[int(self.rng.integers(len(near)))])
        else:
            self._start_walking(p, self.rng.uniform(0, self.side, 2))

    # -- motion -----------------------------------------------------------------------------------

    def _move(self, people: np.ndarray, targets: np.ndarray, speeds: np.ndarray) -> np.ndarray:
        """Step each of `people` towards its target at its speed; (K,) distances left."""
        d = targets - self.pos[people]  # (K, 2)
        dist = np.linalg.norm(d, axis=1)
        step = np.minimum(dist, speeds * self.dt)
        moving = dist > 1e-9
        speed = np.where(moving, step / self.dt / np.where(moving, dist, 1.0), 0.0)  # (K,) per metre left
        self.vel[people] = d * speed[:, None]
        self.pos[people] += self.vel[people] * self.dt
        return dist - step

    def _turn(self, angles: np.ndarray, people: np.ndarray, targets: np.ndarray, rate: float) -> None:
        """Turn each of `people` towards its target angle by at most `rate` radians per second."""
        delta = wrap_angle(targets - angles[people])
        limit = rate * self.dt
        angles[people] = wrap_angle(angles[people] + np.clip(delta, -limit, limit))

    def _heading(self, people: np.ndarray) -> np.ndarray:
        return np.arctan2(self.vel[people, 1], self.vel[people, 0])

    def _keep_apart(self) -> None:
        """Push drifting formations and alone people's spots apart where they came within a metre."""
        alone = np.flatnonzero(self.role == ALONE)
        anchors = np.array([f.centre for f in self.formations] + [self.spot[p] for p in alone]).reshape(-1, 2)
        radii = np.array([f.radius for f in self.formations] + [0.3] * len(alone))
        if len(anchors) < 2:
            return
        d = anchors[:, None] - anchors[None]  # (A, A, 2)
        dist = np.linalg.norm(d, axis=-1) + np.eye(len(anchors)) * 1e9
        overlap = np.clip(radii[:, None] + radii[None] + 1.0 - dist, 0, None)
        push = (d / np.maximum(dist, 1e-6)[..., None] * overlap[..., None]).sum(1) * 0.25
        anchors = np.clip(anchors + push, 0.5, self.side - 0.5)
        for f, centre in zip(self.formations, anchors):
            f.centre = centre
        self.spot[alone] = anchors[len(self.formations):]

    def _motion(self) -> None:
        if self.formations:
            count = len(self.formations)
            drift = 0.9 * np.array([f.drift for f in self.formations]) + self.rng.normal(0, 0.01, (count, 2))
            centres = np.clip(np.array([f.centre for f in self.formations]) + drift * self.dt, 1.0, self.side - 1.0)
            new_speaker = self.rng.random(count) < 0.2 * self.dt
            for f, f_drift, centre, new in zip(self.formations, drift, centres, new_speaker.tolist()):
                f.drift, f.centre = f_drift, centre
                if new or f.speaker not in f.members:
                    f.speaker = f.members[int(self.rng.integers(len(f.members)))]
        self._keep_apart()
        self._members_move()
        self._alone_move()
        self._walkers_move()

    def _members_move(self) -> None:
        """Members walk to their place (at step speed once arrived), face the o-space and look at the speaker."""
        c = self.config
        rows = [(p, *f.centre, f.radius, f.slots[p], f.speaker) for f in self.formations for p in f.members]
        if not rows:
            return
        table = np.array(rows)
        people, centres, speakers = table[:, 0].astype(int), table[:, 1:3], table[:, 5].astype(int)
        places = centres + table[:, 3:4] * np.stack([np.cos(table[:, 4]), np.sin(table[:, 4])], axis=1)
        left = self._move(people, places, np.where(self.arrived[people], c.step_speed, c.walk_speed))
        self.arrived[people] |= left < 0.3
        near = left < 0.8
        to_centre = centres - self.pos[people]
        facing = np.where(near, np.arctan2(to_centre[:, 1], to_centre[:, 0]), self._heading(people))
        self._turn(self.body, people, facing, 3.0)
        look = np.where((speakers != people)[:, None], self.pos[speakers] - self.pos[people], to_centre)
        head = np.where(near, np.arctan2(look[:, 1], look[:, 0]), facing)
        head = self.body[people] + np.clip(wrap_angle(head - self.body[people]), -1.2, 1.2)
        self._turn(self.head, people, head, 4.0)

    def _alone_move(self) -> None:
        """People alone keep to their spot, now and then turn their body, and glance about."""
        people = np.flatnonzero(self.role == ALONE)
        self._move(people, self.spot[people], np.full(len(people), self.config.step_speed))
        turns = self.rng.random(len(people)) < 0.1 * self.dt
        self.body[people] = wrap_angle(self.body[people] + np.where(turns, self.rng.normal(0, 1.0, len(people)), 0.0))
        self._turn(self.head, people, self.body[people] + self.rng.normal(0, 0.4, len(people)), 3.0)

    def _walkers_move(self) -> None:
        """Walkers and people changing group walk to their spot; walkers then pick another, the others stay."""
        people = np.flatnonzero((self.role == WALKER) | (self.role == TRANSIT))
        left = self._move(people, self.spot[people], np.full(len(people), self.config.walk_speed))
        heading = np.where(left > 0, self._heading(people), self.body[people])
        self._turn(self.body, people, heading, 3.0)
        self._turn(self.head, people, heading, 3.0)
        there = people[left <= 0]
        walkers = there[self.role[there] == WALKER]
        self.spot[walkers] = self.rng.uniform(0, self.side, (len(walkers), 2))
        self.role[there[self.role[there] == TRANSIT]] = ALONE

    # -- output -----------------------------------------------------------------------------------

    def truth(self) -> list[list[str]]:
        groups = []
        for f in self.formations:
            here = [self.ids[p] for p in f.members if self.arrived[p]]
            if len(here) >= 2:
                groups.append(here)
        grouped = {pid for g in groups for pid in g}
        return groups + [[pid] for pid in self.ids if pid not in grouped]

    def observe(self) -> Frame:
        """The current state as a frame with observation noise."""
        c, n = self.config, self.config.people
        t = self.step_index * self.dt
        positions = self.pos + self.rng.normal(0, c.position_noise, (n, 2))
        head = self.head + self.rng.normal(0, c.head_noise, n)
        body = self.body + self.rng.normal(0, c.body_noise, n)
        return Frame(f"{t:.3f}", t, self.ids, positions, np.stack([head, body], axis=1), as_groups(self.truth()),
                     self.vel.copy())

    def step(self) -> Frame:
        """Advance one time step (none before the first frame) and return the frame."""
        if self.step_index > 0:
            self._events()
            self._motion()
        frame = self.observe()
        self.step_index += 1
        return frame


def generate(config: SyntheticConfig | None = None, name: str = "synthetic",
             stepped: Callable[[], None] = lambda: None) -> Dataset:
    """A sequence of `config.frames` frames with ground truth from the simulation; `stepped()` after each
    frame (a progress bar)."""
    config = config or SyntheticConfig()
    config.check_fits()
    sim = SceneSimulator(config)
    frames = []
    for _ in range(config.frames):
        frames.append(sim.step())
        stepped()
    return scene_dataset(config, frames, name)


def scene_dataset(config: SyntheticConfig, frames: list[Frame], name: str = "synthetic") -> Dataset:
    """The Dataset of a simulated scene's frames."""
    return Dataset(name=name, frames=frames, angle_names=ANGLE_NAMES, units="m", source=config.describe())


def is_synthetic_spec(name: str) -> bool:
    return re.fullmatch(r"synthetic(:.*)?", name) is not None
