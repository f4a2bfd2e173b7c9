"""The MATLAB layout of the GCFF code, in which most public F-formation data is distributed (CoffeeBreak,
Synth, IDIAP Poster, Cocktail Party's original release, ConfLab's files).

A segment is a folder holding ``features.mat`` (``features``: a 1 x T cell array; cell t an n x 4 or
wider matrix of rows ``[id, x, y, orientation]``, orientation in radians) and, optionally,
``groundtruth.mat`` (``GTgroups``: a 1 x G cell array whose cell g is a cell array of id vectors;
``GTtimestamp``: the 1-based features frame each labels), ``settings.mat`` (``params``: GCFF's
``radius``, ``stride``, ``mdl`` ...), ``timestamps.mat`` (``timestamps``: seconds per frame) and
``ids.csv`` (``number,id`` rows: the person ids the numbers stand for, which this project writes when
it exports people whose ids are not numbers, and reads back).
A folder of such segment folders loads as one dataset with a break in time between segments. Frames
without ground truth are unlabelled. Read with ``scipy.io.loadmat``.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dante.data.fileio import angle_spread, radians_per, read_text, sha256_file
from dante.errors import DataFormatError, DataWarning, InputError
from dante.frames import Dataset, Frame, Groups, canonical_groups

FEATURES_MAT, GROUNDTRUTH_MAT, SETTINGS_MAT, TIMESTAMPS_MAT = ("features.mat", "groundtruth.mat", "settings.mat",
                                                               "timestamps.mat")
IDS_CSV = "ids.csv"  # number,id: what each number of the .mat files stands for (ids that are not numbers)
SEGMENT_GAP = 60.0  # seconds of break in time put between segments of one folder


def is_gcff_folder(folder: Path) -> bool:
    """A segment, or a folder of segments."""
    return (folder / FEATURES_MAT).is_file() or any((sub / FEATURES_MAT).is_file() for sub in _subfolders(folder))


def _subfolders(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []


def _loadmat(path: Path, variables: tuple[str, ...], required: tuple[str, ...]) -> dict:
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        data = loadmat(path, squeeze_me=False, struct_as_record=False)
    except (ValueError, OSError, TypeError, NotImplementedError, MatReadError, EOFError) as e:
        raise DataFormatError(path, 0, f"expected a MATLAB .mat file ({str(e).splitlines()[0][:160]})") from None
    missing = [v for v in required if v not in data]
    if missing:
        found = ", ".join(k for k in data if not k.startswith("__")) or "nothing"
        raise DataFormatError(path, 0, f"expected the variable {missing[0]!r}; the file holds {found}")
    return {v: data[v] for v in variables if v in data}


def _cells(value, path: Path, variable: str) -> list:
    """The cells of a 1 x T (or T x 1) cell array, in order."""
    if not isinstance(value, np.ndarray) or value.dtype != object or min(value.shape, default=0) > 1:
        shape = getattr(value, "shape", type(value).__name__)
        raise DataFormatError(path, 0, f"variable {variable!r}: expected a 1 x T cell array, found {shape}")
    return list(value.ravel())


def _numbers(value, path: Path, what: str) -> np.ndarray:
    """`value` as float64 numbers, or a DataFormatError saying what was found instead (text, a struct)."""
    if not np.size(value):
        return np.zeros(0)
    kind = getattr(getattr(value, "dtype", None), "kind", "")
    found = {"U": "text", "S": "text", "O": "a cell or struct", "V": "a struct"}.get(kind, type(value).__name__)
    if kind in "USV" and kind:  # text is refused even where it reads as a number ('1')
        raise DataFormatError(path, 0, f"{what}: expected numbers, found {found}")
    try:
        return np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError):
        raise DataFormatError(path, 0, f"{what}: expected numbers, found {found}") from None


def _check_finite(values: np.ndarray, path: Path, variable: str, expected: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise DataFormatError(path, 0, f"variable {variable!r}: expected {expected}, found {values[bad[0]]} at "
                                       f"position {bad[0] + 1}")


def _id_text(value) -> str:
    v = float(value)
    return str(int(v)) if v.is_integer() else f"{v:g}"


def read_features(path: Path, scale: float, turn: float) -> list[tuple[tuple[str, ...], np.ndarray, np.ndarray]]:
    """(ids, (n, 2) metres, (n, 1) radians) of each features cell."""
    cells = _cells(_loadmat(path, ("features",), ("features",))["features"], path, "features")
    out = []
    for t, cell in enumerate(cells):
        m = _numbers(cell, path, f"variable 'features', frame {t + 1}") if np.size(cell) else np.zeros((0, 4))
        if m.ndim != 2 or m.shape[1] < 4:
            raise DataFormatError(path, 0, f"variable 'features', frame {t + 1}: expected an n x 4 (or wider) matrix "
                                           f"of [id, x, y, orientation] rows, found shape {m.shape}")
        if not np.isfinite(m[:, :4]).all():
            raise DataFormatError(path, 0, f"variable 'features', frame {t + 1}: expected finite numbers")
        ids = tuple(_id_text(v) for v in m[:, 0])
        if len(set(ids)) != len(ids):
            raise DataFormatError(path, 0, f"variable 'features', frame {t + 1}: person id "
                                           f"{next(i for i in ids if ids.count(i) > 1)} appears twice")
        out.append((ids, m[:, 1:3] * scale, m[:, 3:4] * turn))
    return out


def read_groundtruth(path: Path, frames: int) -> dict[int, list[list[str]]]:
    """features frame index (0-based) -> its groups as written (id lists)."""
    data = _loadmat(path, ("GTgroups", "GTtimestamp"), ("GTgroups",))
    groups = _cells(data["GTgroups"], path, "GTgroups")
    if "GTtimestamp" in data:
        stamps = _numbers(data["GTtimestamp"], path, "variable 'GTtimestamp'").ravel()
        _check_finite(stamps, path, "GTtimestamp", "frame numbers")
        if len(stamps) != len(groups):
            raise DataFormatError(path, 0, f"expected as many GTtimestamp values as GTgroups cells, found "
                                           f"{len(stamps)} and {len(groups)}")
        index = [int(round(s)) - 1 for s in stamps]
        first: dict[int, int] = {}
        for g, k in enumerate(index):
            if k in first:
                raise DataFormatError(path, 0, f"GTtimestamp {g + 1}: frame {k + 1} is labelled again (also by "
                                               f"GTtimestamp {first[k] + 1}); expected each frame labelled once")
            first[k] = g
    elif len(groups) == frames:
        index = list(range(frames))
    else:
        raise DataFormatError(path, 0, f"expected GTtimestamp (the features frame of each GTgroups cell), or one "
                                       f"GTgroups cell per features frame ({frames}); found {len(groups)} cells")
    out = {}
    for g, (k, cell) in enumerate(zip(index, groups)):
        if not 0 <= k < frames:
            raise DataFormatError(path, 0, f"GTtimestamp {g + 1}: frame {k + 1} is not among the {frames} features "
                                           "frames")
        members = list(cell.ravel()) if isinstance(cell, np.ndarray) and cell.dtype == object else [cell]
        written = []
        for member in members:
            values = _numbers(member, path, f"GTgroups {g + 1}").ravel()
            if values.size:
                written.append([_id_text(v) for v in values])
        everyone = [p for group in written for p in group]
        twice = next((p for p in everyone if everyone.count(p) > 1), None)
        if twice is not None:
            raise DataFormatError(path, 0, f"GTgroups {g + 1} (frame {k + 1}): person {twice} is in two groups; "
                                           "expected each person in one group")
        out[k] = written
    return out


def read_timestamps(path: Path, frames: int) -> np.ndarray | None:
    if not path.is_file():
        return None
    stamps = _numbers(_loadmat(path, ("timestamps",), ("timestamps",))["timestamps"], path,
                      "variable 'timestamps'").ravel()
    _check_finite(stamps, path, "timestamps", "seconds")
    if len(stamps) != frames:
        raise DataFormatError(path, 0, f"variable 'timestamps': expected {frames} values (one per features frame), "
                                       f"found {len(stamps)}")
    return stamps


def read_settings(path: Path) -> dict[str, float]:
    """GCFF's parameters of a segment (radius, stride, mdl, ...) as numbers, where settings.mat has them."""
    if not path.is_file():
        return {}
    params = _loadmat(path, ("params",), ("params",))["params"]
    record = params.ravel()[0] if isinstance(params, np.ndarray) and params.size else params
    out = {}
    for name in getattr(record, "_fieldnames", []):
        value = np.asarray(getattr(record, name)).ravel()
        if value.size == 1 and np.issubdtype(value.dtype, np.number):
            out[name] = float(value[0])
    return out


class _Unknown:
    """People a frame's groups list that its features do not hold (annotated but not tracked)."""

    def __init__(self):
        self.people, self.frames = 0, []

    def note(self, where: str) -> str | None:
        if not self.people:
            return None
        shown = ", ".join(self.frames[:5]) + (" ..." if len(self.frames) > 5 else "")
        return (f"{where}: {self.people} person entries in groups are not in their frame's features (annotated, not "
                f"tracked) in {len(self.frames)} frame(s) ({shown}); they are dropped")


def _partition(ids: tuple[str, ...], written: list[list[str]], key: str, unknown: _Unknown) -> Groups:
    present = set(ids)
    kept, dropped, placed = [], 0, set()
    for group in written:
        dropped += sum(p not in present for p in group)
        here = [p for p in group if p in present and p not in placed]
        placed.update(here)
        if here:
            kept.append(here)
    if dropped:
        unknown.people += dropped
        unknown.frames.append(key)
    kept += [[p] for p in ids if p not in placed]
    return canonical_groups(ids, kept)


def load_segment(folder: Path, scale: float, turn: float, prefix: str = "", offset: float = 0.0,
                 unknown: _Unknown | None = None) -> tuple[list[Frame], dict[str, str], dict[str, float]]:
    """The frames of one segment folder, the sha256 of its files and its GCFF settings."""
    unknown = unknown or _Unknown()
    features = read_features(folder / FEATURES_MAT, scale, turn)
    gt_path = folder / GROUNDTRUTH_MAT
    groups = read_groundtruth(gt_path, len(features)) if gt_path.is_file() else {}
    names = read_id_map(folder / IDS_CSV)
    if names:
        features = [(tuple(names.get(i, i) for i in ids), xy, a) for ids, xy, a in features]
        groups = {t: [[names.get(i, i) for i in g] for g in written] for t, written in groups.items()}
    stamps = read_timestamps(folder / TIMESTAMPS_MAT, len(features))
    times = stamps - stamps[0] + offset if stamps is not None and len(stamps) else offset + np.arange(len(features))
    frames = []
    for t, (ids, positions, angles) in enumerate(features):
        key = f"{prefix}{t + 1}"
        labels = _partition(ids, groups[t], key, unknown) if t in groups else None
        frames.append(Frame(key, float(times[t]), ids, positions, angles, labels))
    files = [folder / n for n in (FEATURES_MAT, GROUNDTRUTH_MAT, SETTINGS_MAT, TIMESTAMPS_MAT, IDS_CSV)]
    sha = {f"{prefix}{p.name}": sha256_file(p) for p in files if p.is_file()}
    return frames, sha, read_settings(folder / SETTINGS_MAT)


def load_gcff_folder(folder: str | Path, *, scale: float = 1.0, angle_units: str = "rad",
                     name: str | None = None) -> Dataset:
    """A segment folder, or a folder of segment folders (one dataset, a break in time between them).
    `scale`: metres per unit of the files (1 / pixels per metre for image coordinates)."""
    folder = Path(folder)
    turn = radians_per(angle_units)
    segments = [folder] if (folder / FEATURES_MAT).is_file() else [s for s in _subfolders(folder)
                                                                   if (s / FEATURES_MAT).is_file()]
    if not segments:
        raise InputError(f"{folder}: expected {FEATURES_MAT} (or segment folders holding one)")
    unknown, sha = _Unknown(), {}
    frames: list[Frame] = []
    settings: dict[str, float] = {}
    for segment in segments:
        prefix = "" if segment == folder else f"{segment.name}/"
        offset = frames[-1].time + SEGMENT_GAP if frames else 0.0
        seg_frames, seg_sha, seg_settings = load_segment(segment, scale, turn, prefix, offset, unknown)
        frames += seg_frames
        sha.update(seg_sha)
        settings = settings or seg_settings
    notes = [n for n in (unknown.note(str(folder)),) if n]
    for note in notes:
        warnings.warn(note, DataWarning, stacklevel=3)
    raw = angle_spread(np.concatenate([f.angles.ravel() for f in frames] or [np.zeros(0)]))
    return Dataset(name=name or folder.name, frames=frames, angle_names=("head",), units="m", source=str(folder),
                   sha256=sha, notes=notes, raw_angles=raw, params=gcff_params(settings, scale))


def gcff_params(settings: dict[str, float], scale: float) -> dict[str, dict[str, float]]:
    """GCFF's own parameters from settings.mat in metres (the stride a length, the MDL cost an area)."""
    out = {}
    if "stride" in settings:
        out["stride"] = settings["stride"] * scale
    if "mdl" in settings:
        out["mdl"] = settings["mdl"] * scale * scale
    return {"gcff": out} if out else {}


def read_id_map(path: Path) -> dict[str, str]:
    """number (as the .mat files' ids read) -> person id, from ids.csv ({}: no such file)."""
    if not path.is_file():
        return {}
    out: dict[str, str] = {}
    for line_number, line in enumerate(read_text(path).splitlines(), 1):
        if line_number == 1 and line.strip() == "number,id" or not line.strip():
            continue
        number, sep, pid = line.partition(",")
        try:
            key = _id_text(float(number))
        except ValueError:
            key = ""
        if not sep or not key or not pid:
            raise DataFormatError(path, line_number, f"expected 'number,id' (a number, then the person id it stands "
                                                     f"for), found {line[:60]!r}")
        if key in out:
            raise DataFormatError(path, line_number, f"number {key} is given twice; expected one id per number")
        out[key] = pid
    return out


def id_numbers(frames: list[Frame]) -> dict[str, float] | None:
    """Each person id's number in GCFF's numeric files: None when every id is a number already, else 1, 2,
    ... in order of first appearance (written to ids.csv)."""
    ids = dict.fromkeys(p for f in frames for p in f.ids)
    return None if all(_is_number(p) for p in ids) else {p: float(k) for k, p in enumerate(ids, 1)}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def segment_files(frames: list[Frame]) -> dict[str, bytes]:
    """A GCFF segment of these frames, file name -> bytes: features.mat (metres, the first angle in
    radians), timestamps.mat, groundtruth.mat of the labelled frames and, when some id is not a number,
    ids.csv naming what each number stands for."""
    numbers = id_numbers(frames)
    number = float if numbers is None else numbers.__getitem__
    features: np.ndarray = np.empty((1, len(frames)), dtype=object)
    for t, f in enumerate(frames):
        ids = np.array([[number(p)] for p in f.ids], dtype=np.float64).reshape(f.n, 1)
        features[0, t] = np.hstack([ids, f.positions, f.angles[:, :1]])
    files = {FEATURES_MAT: _mat({"features": features}),
             TIMESTAMPS_MAT: _mat({"timestamps": np.array([[f.time for f in frames]], dtype=np.float64)}),
             GROUNDTRUTH_MAT: groundtruth_bytes(frames, number)}
    if numbers is not None:
        rows = "".join(f"{int(n)},{p}\n" for p, n in numbers.items())
        files[IDS_CSV] = ("number,id\n" + rows).encode("utf-8")
    return files


def _mat(variables: dict) -> bytes:
    from scipy.io import savemat

    buffer = io.BytesIO()
    savemat(buffer, variables, do_compression=True)
    return buffer.getvalue()


def groundtruth_bytes(frames: list[Frame], number: Callable[[str], float] | None = None) -> bytes:
    """GCFF's groundtruth.mat of the labelled frames: GTgroups (cells of id row vectors) and GTtimestamp
    (each one's 1-based frame index), as MATLAB reads them (cells as object arrays). `number`: each id's
    number (default: the ids are numbers; see `id_numbers`)."""
    number = number or _numeric_id
    labelled = [(k, f) for k, f in enumerate(frames) if f.groups is not None]
    cells: np.ndarray = np.empty((1, len(labelled)), dtype=object)
    for c, (_, f) in enumerate(labelled):
        written = f.groups or ()
        groups: np.ndarray = np.empty((1, len(written)), dtype=object)
        for g, group in enumerate(written):
            groups[0, g] = np.array([[number(p) for p in group]], dtype=np.float64)
        cells[0, c] = groups
    stamps = np.array([[k + 1 for k, _ in labelled]], dtype=np.float64)
    return _mat({"GTgroups": cells, "GTtimestamp": stamps})


def _numeric_id(pid: str) -> float:
    try:
        return float(pid)
    except ValueError:
        raise InputError(f"person id {pid!r} is not a number; GCFF's .mat files hold numeric ids: export the whole "
                         "segment (`segment_files`), whose ids.csv names what each number stands for") from None
