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

Errors: :class:`MapError` (a ValueError; :class:`MapFileNotFound` is also a
FileNotFoundError) naming the file (and the line for text formats). Sizes are
checked before anything is allocated: a map larger than ``max_cells`` cells
(default :data:`DEFAULT_MAX_CELLS`) is refused with :class:`MapTooLarge`; ROS
``map.yaml`` files are limited to :data:`MAX_YAML_BYTES` bytes, nesting depth
:data:`MAX_YAML_DEPTH` and :data:`MAX_YAML_EVENTS` parser events (no alias
expansion happens: ``yaml.safe_load`` shares aliased objects).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from apfnav.nav.grid import GridMap

PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")
_PASS_CODES = np.frombuffer(b".GS", dtype=np.uint8)

DEFAULT_MAX_CELLS = 100_000_000
"""Largest map accepted by default (cells): 10^8, e.g. 10000 x 10000 (100 MB as a
boolean grid). Raise it with ``max_cells=`` (``apfnav plan --max-cells``)."""
MAX_YAML_BYTES = 1 << 20
MAX_YAML_DEPTH = 50
MAX_YAML_EVENTS = 100_000


class MapError(ValueError):
    """A map file that cannot be used: the message names the file (and line)."""


class MapFileNotFound(MapError, FileNotFoundError):
    """A map (or its image) that does not exist."""


class MapTooLarge(MapError):
    """A map larger than the cell limit; the message gives the size and the limit."""


def check_map_size(rows: int, cols: int, source: str | Path, max_cells: int) -> None:
    """Refuse a ``rows x cols`` map before allocating it.

    Raises
    ------
    MapError
        Non-positive dimensions (named with ``source``).
    MapTooLarge
        ``rows * cols > max_cells``.
    """
    if rows < 1 or cols < 1:
        raise MapError(f"{source}: map dimensions must be >= 1, got width {cols} x "
                       f"height {rows}")
    if rows * cols > max_cells:
        raise MapTooLarge(f"{source}: map of {cols} x {rows} = {rows * cols:.3g} cells exceeds "
                          f"the limit of {max_cells:.3g} cells (raise it with --max-cells)")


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
        raise MapFileNotFound(f"{path}: no such map file")
    return path


def _read_bytes(p: Path) -> bytes:
    try:
        return p.read_bytes()
    except OSError as exc:
        raise MapError(f"{p}: cannot read: {exc.strerror or exc}") from None


def load_map(path: str | Path, *, max_cells: int = DEFAULT_MAX_CELLS) -> GridMap:
    """Load a map by extension: ``.map`` (MovingAI), ``.yaml``/``.yml`` (ROS), ``.npy``.

    Maps of more than ``max_cells`` cells are refused (:class:`MapTooLarge`) before
    their grid is allocated.
    """
    p = _need(Path(path))
    ext = p.suffix.lower()
    if ext == ".map":
        return load_movingai(p, max_cells=max_cells)
    if ext in (".yaml", ".yml"):
        return load_ros_yaml(p, max_cells=max_cells)
    if ext == ".npy":
        return load_npy(p, max_cells=max_cells)
    raise MapError(f"{p}: unknown map format {ext!r} (expected .map, .yaml or .npy)")


def _read_text(p: Path) -> list[str]:
    try:
        return _read_bytes(p).decode("ascii").splitlines()
    except UnicodeDecodeError as exc:
        raise MapError(f"{p}: not an ASCII text file ({exc.reason})") from None


def _header_lines(p: Path, max_cells: int) -> list[str]:
    """The text of a ``.map`` file, refusing files far larger than ``max_cells`` cells
    could be (one byte and a line break per cell, plus a header) unread."""
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise MapError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if size > 2 * max_cells + 4096:
        raise MapTooLarge(f"{p}: {size} bytes is more than a map of at most {max_cells:.3g} "
                          f"cells can hold (raise the limit with --max-cells)")
    return _read_text(p)


def load_movingai(path: str | Path, *, max_cells: int = DEFAULT_MAX_CELLS) -> GridMap:
    """Parse a MovingAI octile ``.map`` file (header size checked before allocating)."""
    p = _need(Path(path))
    lines = _header_lines(p, max_cells)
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
            raise MapError(f"{p}:{i}: expected 'key value' header line, got {line!r}")
        header[parts[0].lower()] = parts[1]
    else:
        raise MapError(f"{p}: missing 'map' line after the header")
    if header.get("type", "octile") != "octile":
        raise MapError(f"{p}: unsupported map type {header['type']!r} (expected octile)")
    try:
        h, w = int(header["height"]), int(header["width"])
    except KeyError as exc:
        raise MapError(f"{p}: header lacks {exc.args[0]!r}") from None
    except ValueError:
        raise MapError(f"{p}: height/width must be integers") from None
    check_map_size(h, w, p, max_cells)
    rows = lines[i:i + h]
    if len(rows) < h:
        raise MapError(f"{p}:{i + len(rows)}: expected {h} map rows, found {len(rows)}")
    occ = np.zeros((h, w), dtype=bool)
    for r, row in enumerate(rows):
        row = row.rstrip("\r\n")
        if len(row) != w:
            raise MapError(f"{p}:{i + r + 1}: row has {len(row)} characters, expected {w}")
        bad = set(row) - PASSABLE - BLOCKED
        if bad:
            raise MapError(f"{p}:{i + r + 1}: unknown terrain {''.join(sorted(bad))!r}")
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
        raise MapFileNotFound(f"{p}: no such scenario file")
    out = []
    for n, line in enumerate(_read_text(p), start=1):
        s = line.strip()
        if not s or (n == 1 and s.lower().startswith("version")):
            continue
        parts = s.split("\t") if "\t" in s else s.split()
        if len(parts) != 9:
            raise MapError(f"{p}:{n}: expected 9 fields, got {len(parts)}")
        try:
            b, w, h, sx, sy, gx, gy = (int(parts[k]) for k in (0, 2, 3, 4, 5, 6, 7))
            opt = float(parts[8])
        except ValueError as exc:
            raise MapError(f"{p}:{n}: {exc}") from None
        out.append(Scenario(b, parts[1], w, h, (sx, sy), (gx, gy), opt))
    return out


def load_npy(path: str | Path, *, max_cells: int = DEFAULT_MAX_CELLS) -> GridMap:
    """Load a 2-D boolean or 0/1 ``.npy`` grid (True = obstacle).

    The header (shape, dtype) is read and checked before the data: an empty, 1-D,
    3-D, object or oversized array is refused without loading it.
    """
    p = _need(Path(path))
    try:
        with open(p, "rb") as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(f)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    except OSError as exc:
        raise MapError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:  # empty file, bad magic, bad header
        raise MapError(f"{p}: not a valid .npy array ({exc})") from None
    if len(shape) != 2 or min(shape) < 1:
        raise MapError(f"{p}: expected a non-empty 2-D array, got shape {shape}")
    if dtype.hasobject or not (np.issubdtype(dtype, np.bool_) or np.issubdtype(dtype, np.number)):
        raise MapError(f"{p}: expected a boolean or 0/1 array, got dtype {dtype}")
    check_map_size(shape[0], shape[1], p, max_cells)
    try:
        arr = np.load(p, allow_pickle=False)
    except (ValueError, OSError) as exc:  # truncated data
        raise MapError(f"{p}: not a valid .npy array ({exc})") from None
    if arr.dtype != bool and not np.isin(arr, (0, 1)).all():
        raise MapError(f"{p}: expected a boolean or 0/1 array, got dtype {arr.dtype}")
    return GridMap(arr.astype(bool))


def _read_pgm(p: Path, max_cells: int) -> np.ndarray:
    """A binary (P5) or ASCII (P2) PGM as float grey levels scaled to 0..255.

    Header checked before the pixels are read: magic, positive width and height
    within ``max_cells``, ``1 <= maxval <= 65535``, enough pixel data.
    """
    data = _read_bytes(p)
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
            raise MapError(f"{p}: truncated PGM header")
        tokens.append(data[start:pos])
        if len(tokens) == 1 and tokens[0] not in (b"P5", b"P2"):
            raise MapError(f"{p}: not a PGM image (magic {tokens[0][:8]!r})")
    magic = tokens[0]
    try:
        w, h, maxval = int(tokens[1]), int(tokens[2]), int(tokens[3])
    except ValueError:
        raise MapError(f"{p}: bad PGM header (width, height and maxval must be "
                       f"integers)") from None
    check_map_size(h, w, p, max_cells)
    if not 1 <= maxval <= 65535:
        raise MapError(f"{p}: PGM maxval must be in [1, 65535], got {maxval}")
    if magic == b"P5":
        dt = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = w * h * dt.itemsize
        have = max(len(data) - (pos + 1), 0)
        if have < need:
            raise MapError(f"{p}: truncated PGM: {have} bytes of pixel data, the header "
                           f"({w}x{h}, maxval {maxval}) needs {need}")
        raw = np.frombuffer(data, dtype=dt, count=w * h, offset=pos + 1)
    else:
        raw = np.array(data[pos:].split()[: w * h], dtype=np.int64)
        if raw.size != w * h:
            raise MapError(f"{p}: truncated PGM: {raw.size} pixels, the header says {w}x{h}")
    if raw.max(initial=0) > maxval:
        raise MapError(f"{p}: PGM pixel value {int(raw.max())} exceeds maxval {maxval}")
    return raw.reshape(h, w).astype(np.float64) * (255.0 / maxval)


def flow_depth_line(text: str, max_depth: int) -> int | None:
    """The 1-based line where YAML flow brackets (``[`` / ``{``) first nest deeper than
    ``max_depth``, or None.

    A linear scan of the raw text (quoted scalars and comments skipped) run before
    PyYAML's scanner, whose simple-key bookkeeping is quadratic in the flow depth (5000
    nested ``[`` take seconds before the first event comes out).
    """
    depth = 0
    line = 1
    quote = ""
    prev = "\n"
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line += 1
        if quote:
            if ch == "\\" and quote == '"':
                i += 2
                continue
            if ch == quote:
                quote = ""
        elif ch in "'\"" and (prev in " \t\n[{,:" or i == 0):
            quote = ch
        elif ch == "#" and prev in " \t\n":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif ch in "[{":
            depth += 1
            if depth > max_depth:
                return line
        elif ch in "]}":
            depth = max(depth - 1, 0)
        prev = ch
        i += 1
    return None


def yaml_bounds_problem(text: str, max_depth: int, max_events: int | None = None
                        ) -> tuple[int | None, str] | None:
    """``(line, problem)`` when YAML ``text`` nests deeper than ``max_depth`` or has more
    than ``max_events`` parser events, else None (``line`` 1-based, None if unknown).

    Flow brackets are counted on the raw text first (:func:`flow_depth_line`), then
    block nesting on PyYAML's event stream (iterative, unlike its recursive composer).
    Syntax errors propagate as ``yaml.YAMLError``.
    """
    import yaml

    line = flow_depth_line(text, max_depth)
    if line is not None:
        return line, f"YAML nested deeper than {max_depth} levels"
    depth = events = 0
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        events += 1
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                return ev.start_mark.line + 1, f"YAML nested deeper than {max_depth} levels"
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        if max_events is not None and events > max_events:
            return None, f"YAML has more than {max_events} items"
    return None


def load_ros_yaml(path: str | Path, *, unknown_is_obstacle: bool = True,
                  max_cells: int = DEFAULT_MAX_CELLS) -> GridMap:
    """Load a ROS map_server ``map.yaml`` and its PGM/PNG image.

    Cells with ``p > occupied_thresh`` are obstacles; cells between the two
    thresholds (unknown) are obstacles too unless ``unknown_is_obstacle=False``.
    The YAML is bounded (size, depth, items) and the image's size is checked
    from its header before its pixels are decoded.
    """
    import yaml

    p = _need(Path(path))
    raw = _read_bytes(p)
    if len(raw) > MAX_YAML_BYTES:
        raise MapError(f"{p}: {len(raw)} bytes is too large for a map.yaml "
                       f"(limit {MAX_YAML_BYTES})")
    try:
        text = raw.decode("utf-8")
        problem = yaml_bounds_problem(text, MAX_YAML_DEPTH, MAX_YAML_EVENTS)
        if problem is not None:
            line, what = problem
            raise MapError(f"{p}{'' if line is None else f':{line}'}: {what}")
        meta = yaml.safe_load(text)
    except UnicodeDecodeError as exc:
        raise MapError(f"{p}: not a UTF-8 text file ({exc.reason})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise MapError(f"{p}{where}: invalid YAML ({problem})") from None
    if not isinstance(meta, dict):
        raise MapError(f"{p}: expected a mapping of map_server keys")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapError(f"{p}: missing key {key!r}")
    res = meta["resolution"]
    if isinstance(res, bool) or not isinstance(res, (int, float)) or not res > 0:
        raise MapError(f"{p}: key 'resolution' must be > 0, got {res!r}")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) in (2, 3)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)):
        raise MapError(f"{p}: key 'origin' must be [x, y, yaw] numbers, got {origin!r}")
    values = {}
    for key, default in (("occupied_thresh", 0.65), ("free_thresh", 0.196), ("negate", 0)):
        v = meta.get(key, default)
        if isinstance(v, bool) and key != "negate" or not isinstance(v, (int, float)):
            raise MapError(f"{p}: key {key!r} must be a number, got {v!r}")
        values[key] = v
    occ_t, free_t = float(values["occupied_thresh"]), float(values["free_thresh"])
    negate = bool(values["negate"])
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise MapError(f"{p}: key 'image' must be a file name, got {image!r}")
    img_path = Path(image)
    if not img_path.is_absolute():
        img_path = p.parent / img_path
    if not img_path.is_file():
        raise MapFileNotFound(f"{p}: key 'image': no such file {img_path}")
    if img_path.suffix.lower() == ".pgm":
        v = _read_pgm(img_path, max_cells)
    else:
        v = _read_image(img_path, max_cells)
    occ_prob = v / 255.0 if negate else (255.0 - v) / 255.0
    occupied = occ_prob > occ_t
    if unknown_is_obstacle:
        occupied |= ~(occ_prob < free_t)
    return GridMap(occupied, resolution_m=float(res),
                   origin_m=(float(origin[0]), float(origin[1])))


def _read_image(img_path: Path, max_cells: int) -> np.ndarray:
    """A PNG (or any Pillow image) as float grey levels 0..255, size checked first."""
    import warnings

    from PIL import Image  # matplotlib's own dependency

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(img_path) as im:
                w, h = im.size
                check_map_size(h, w, img_path, max_cells)
                return np.asarray(im.convert("L"), dtype=np.float64)
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError,
            Image.DecompressionBombWarning) as exc:
        if isinstance(exc, MapError):
            raise
        raise MapError(f"{img_path}: cannot read image ({exc})") from None
