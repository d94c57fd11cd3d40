"""MCAP recordings of sessions with Foxglove schemas (``output.mcap``, ``apfnav convert``).

* :mod:`apfnav.recording.messages` -- Foxglove protobuf messages from arrays;
* :mod:`apfnav.recording.writer` -- the MCAP file (:class:`McapRecording`);
* :mod:`apfnav.recording.session` -- the session's observer (:class:`SessionRecorder`);
* :mod:`apfnav.recording.convert` -- a recording from an existing ``log.jsonl``;
* :mod:`apfnav.recording.reader` -- reading one back (tests, tools).

Needs the optional ``viz`` extra: ``pip install 'apfnav[viz]'``. Importing this
package does not import it; :func:`recorder_for` says what is missing.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from apfnav.errors import InputError

if TYPE_CHECKING:
    from apfnav.build import SessionParts
    from apfnav.config import ExperimentConfig

MCAP_FILE = "session.mcap"
VIZ_MODULES = ("mcap", "mcap_protobuf", "foxglove_schemas_protobuf")


class _NoRecorder:
    """The recorder of a session without ``output.mcap``: does nothing."""

    path = None
    kept = None

    def on_tick(self, **kwargs: Any) -> None:
        pass

    def on_summary(self, summary: dict[str, Any]) -> None:
        pass

    def close(self) -> None:
        pass


NO_RECORDER = _NoRecorder()
"""The recorder of a session that records nothing."""


def require_viz(what: str = "output.mcap") -> None:
    """Raise :class:`InputError` naming the extra when a ``viz`` package is missing."""
    import importlib.util

    missing = [m for m in VIZ_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise InputError(f"{what}: MCAP recordings need {', '.join(missing)}: "
                         "pip install 'apfnav[viz]'")


def recorder_for(cfg: ExperimentConfig, out_dir: Path | None, parts: SessionParts) -> Any:
    """The session's recorder: a :class:`~apfnav.recording.session.SessionRecorder`
    writing ``out_dir/session.mcap`` when ``output.mcap`` is on (``true`` or
    ``failed``) and there is an output directory, else one that does nothing."""
    mode = cfg.output.mcap
    if out_dir is None or mode is False:
        return NO_RECORDER
    require_viz()
    from apfnav import __version__
    from apfnav.recording.session import RecordingOptions, SessionRecorder

    o, pred = cfg.output, cfg.tracking.prediction
    options = RecordingOptions(points_rate_hz=o.mcap_points_rate_hz,
                               points_max=o.mcap_points_max,
                               costmap_rate_hz=o.mcap_costmap_rate_hz,
                               prediction_step_s=pred.step_s,
                               prediction_horizon_s=pred.horizon_s,
                               keep="failed" if mode == "failed" else "all")
    camera = getattr(parts.camera, "camera_in_base", None)
    meta = {"apfnav": {"version": __version__, "config": str(cfg.source_path or ""),
                       "name": str(cfg.name or ""), "seed": str(cfg.session.seed),
                       "driver": parts.driver_name, "time": "simulated session time"}}
    return SessionRecorder(Path(out_dir) / MCAP_FILE, options, static_grid=parts.static_grid,
                           costmap=parts.costmap, planner=parts.planner,
                           camera_in_base=camera, metadata=meta)
