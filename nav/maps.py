"""Map and scenario loaders; every loader returns a :class:`apfnav.nav.grid.GridMap`.

* MovingAI ``.map`` (Sturtevant 2012, "Benchmarks for grid-based pathfinding"):
  header ``type octile`` / ``height H`` / ``width W`` / ``map``, then H rows of W
  characters; ``.``, ``G``, ``S`` passable, ``@``, ``O``, ``T``, ``W`` blocked.
* MovingAI ``.scen``: ``version 1`` then lines ``bucket map width height sx sy gx gy
  optimal_length`` (tab or space separated).
* ROS map_server ``map.yaml`` + PGM/PNG image: ``image``, ``resolution``, ``origin``
  ``[x, y, yaw]`` (lower-left corner), ``negate``, ``occupied_thresh``,
  ``free_thresh``. Occupancy ``p = (255 - v) / 255`` (``v / 255`` when negated);
  occupied when ``p > occupied_thresh``, free when ``p < free_thresh``, unknown
  otherwise -- unknown cells are treated as obstacles for planning.
* ``.npy``: a 2-D boolean (or 0/1) array, True = obstacle.

Errors: FileNotFoundError / ValueError naming the file (and the line for text
formats).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from apfnav.nav.grid import GridMap

PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")
_PASS_CODES = np.frombuffer(b".GS", dtype=np.uint8)


@dataclass(frozen=True)
class Scenario:
    """One MovingAI scenario: cells are (col, row); ``optimal_length`` in cells."""

    bucket: int
    map_name: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def _need(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such map file")
    return path


def load_map(path: str | Path) -> GridMap:
    """Load a map by extension: ``.map`` (MovingAI), ``.yaml``/``.yml`` (ROS), ``.npy``."""
    p = _need(Path(path))
    ext = p.suffix.lower()
    if ext == ".map":
        return load_movingai(p)
    if ext in (".yaml", ".yml"):
        return load_ros_yaml(p)
    if ext == ".npy":
        return load_npy(p)
    raise ValueError(f"{p}: unknown map format {ext!r} (expected .map, .yaml or .npy)")


def _read_text(p: Path) -> list[str]:
    try:
        return p.read_text(encoding="ascii").splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not an ASCII text file ({exc.reason})") from exc


def load_movingai(path: str | Path) -> GridMap:
    """Parse a MovingAI octile ``.map`` file."""
    p = _need(Path(path))
    lines = _read_text(p)
    header: dict[str, str] = {}
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        parts = line.split()
        if len(parts) != 2:
            raise ValueError(f"{p}:{i}: expected 'key value' header line, got {line!r}")
        header[parts[0].lower()] = parts[1]
    else:
        raise ValueError(f"{p}: missing 'map' line after the header")
    if header.get("type", "octile") != "octile":
        raise ValueError(f"{p}: unsupported map type {header['type']!r} (expected octile)")
    try:
        h, w = int(header["height"]), int(header["width"])
    except KeyError as exc:
        raise ValueError(f"{p}: header lacks {exc.args[0]!r}") from exc
    except ValueError as exc:
        raise ValueError(f"{p}: height/width must be integers") from exc
    if h < 1 or w < 1:
        raise ValueError(f"{p}: height and width must be >= 1, got {h}x{w}")
    rows = lines[i:i + h]
    if len(rows) < h:
        raise ValueError(f"{p}:{i + len(rows)}: expected {h} map rows, found {len(rows)}")
    occ = np.zeros((h, w), dtype=bool)
    for r, row in enumerate(rows):
        row = row.rstrip("\r\n")
        if len(row) != w:
            raise ValueError(f"{p}:{i + r + 1}: row has {len(row)} characters, expected {w}")
        bad = set(row) - PASSABLE - BLOCKED
        if bad:
            raise ValueError(f"{p}:{i + r + 1}: unknown terrain {''.join(sorted(bad))!r}")
        occ[r] = ~np.isin(np.frombuffer(row.encode(), dtype=np.uint8), _PASS_CODES)
    return GridMap(occ)


def save_movingai(path: str | Path, occupied: np.ndarray) -> None:
    """Write a boolean grid as a MovingAI octile map ('@' obstacle, '.' free)."""
    occ = np.asarray(occupied, dtype=bool)
    body = "\n".join("".join("@" if v else "." for v in row) for row in occ)
    Path(path).write_text(f"type octile\nheight {occ.shape[0]}\nwidth {occ.shape[1]}\nmap\n"
                          f"{body}\n", encoding="ascii")


def load_scen(path: str | Path) -> list[Scenario]:
    """Parse a MovingAI ``.scen`` file into scenarios (start/goal as (col, row))."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such scenario file")
    out = []
    for n, line in enumerate(_read_text(p), start=1):
        s = line.strip()
        if not s or (n == 1 and s.lower().startswith("version")):
            continue
        parts = s.split("\t") if "\t" in s else s.split()
        if len(parts) != 9:
            raise ValueError(f"{p}:{n}: expected 9 fields, got {len(parts)}")
        try:
            b, w, h, sx, sy, gx, gy = (int(parts[k]) for k in (0, 2, 3, 4, 5, 6, 7))
            opt = float(parts[8])
        except ValueError as exc:
            raise ValueError(f"{p}:{n}: {exc}") from exc
        out.append(Scenario(b, parts[1], w, h, (sx, sy), (gx, gy), opt))
    return out


def load_npy(path: str | Path) -> GridMap:
    """Load a 2-D boolean or 0/1 ``.npy`` grid (True = obstacle)."""
    p = _need(Path(path))
    try:
        arr = np.load(p, allow_pickle=False)
    except ValueError as exc:
        raise ValueError(f"{p}: not a valid .npy array ({exc})") from exc
    if arr.ndim != 2 or min(arr.shape) < 1:
        raise ValueError(f"{p}: expected a non-empty 2-D array, got shape {arr.shape}")
    if arr.dtype != bool:
        if not np.issubdtype(arr.dtype, np.number) or not np.isin(arr, (0, 1)).all():
            raise ValueError(f"{p}: expected a boolean or 0/1 array, got dtype {arr.dtype}")
    return GridMap(arr.astype(bool))


def _read_pgm(p: Path) -> np.ndarray:
    data = p.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while pos < len(data) and data[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise ValueError(f"{p}: truncated PGM header")
        tokens.append(data[start:pos])
    magic = tokens[0]
    try:
        w, h, maxval = int(tokens[1]), int(tokens[2]), int(tokens[3])
    except ValueError as exc:
        raise ValueError(f"{p}: bad PGM header") from exc
    if magic == b"P5":
        dt = np.dtype(">u2") if maxval > 255 else np.uint8
        raw = np.frombuffer(data, dtype=dt, count=w * h, offset=pos + 1)
    elif magic == b"P2":
        raw = np.array(data[pos:].split()[: w * h], dtype=np.int64)
    else:
        raise ValueError(f"{p}: not a PGM image (magic {magic!r})")
    if raw.size != w * h:
        raise ValueError(f"{p}: PGM has {raw.size} pixels, header says {w}x{h}")
    return raw.reshape(h, w).astype(np.float64) * (255.0 / maxval)


def load_ros_yaml(path: str | Path, *, unknown_is_obstacle: bool = True) -> GridMap:
    """Load a ROS map_server ``map.yaml`` and its PGM/PNG image.

    Cells with ``p > occupied_thresh`` are obstacles; cells between the two
    thresholds (unknown) are obstacles too unless ``unknown_is_obstacle=False``.
    """
    import yaml

    p = _need(Path(path))
    try:
        meta = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        raise ValueError(f"{p}{where}: invalid YAML ({exc})") from exc
    if not isinstance(meta, dict):
        raise ValueError(f"{p}: expected a mapping of map_server keys")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise ValueError(f"{p}: missing key {key!r}")
    res = meta["resolution"]
    if not isinstance(res, (int, float)) or res <= 0:
        raise ValueError(f"{p}: key 'resolution' must be > 0, got {res!r}")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) in (2, 3)):
        raise ValueError(f"{p}: key 'origin' must be [x, y, yaw], got {origin!r}")
    occ_t = float(meta.get("occupied_thresh", 0.65))
    free_t = float(meta.get("free_thresh", 0.196))
    negate = bool(meta.get("negate", 0))
    img_path = Path(meta["image"])
    if not img_path.is_absolute():
        img_path = p.parent / img_path
    if not img_path.is_file():
        raise FileNotFoundError(f"{p}: key 'image': no such file {img_path}")
    if img_path.suffix.lower() == ".pgm":
        v = _read_pgm(img_path)
    else:
        from PIL import Image  # matplotlib's own dependency

        try:
            with Image.open(img_path) as im:
                v = np.asarray(im.convert("L"), dtype=np.float64)
        except OSError as exc:
            raise ValueError(f"{img_path}: cannot read image ({exc})") from exc
    occ_prob = v / 255.0 if negate else (255.0 - v) / 255.0
    occupied = occ_prob > occ_t
    if unknown_is_obstacle:
        occupied |= ~(occ_prob < free_t)
    return GridMap(occupied, resolution_m=float(res),
                   origin_m=(float(origin[0]), float(origin[1])))
