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
from typing import TYPE_CHECKING, Any, Protocol

from apfnav.errors import InputError

if TYPE_CHECKING:
    from apfnav.build import SessionParts
    from apfnav.config import ExperimentConfig
    from apfnav.recording.session import SessionRecorder

MCAP_FILE = "session.mcap"
VIZ_MODULES = ("mcap", "mcap_protobuf", "foxglove_schemas_protobuf")


class TickObserver(Protocol):
    """What the session calls at the end of every tick and once at the end: the
    recorder, the live view, :data:`NO_RECORDER`, or several behind :class:`Observers`."""

    def on_tick(self, **kwargs: Any) -> None: ...

    def on_summary(self, summary: dict[str, Any]) -> None: ...

    def close(self) -> None: ...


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


class Observers:
    """Several end-of-tick observers behind one: each gets every call; :meth:`close`
    closes them all, even when one raises."""

    def __init__(self, observers: list[TickObserver]) -> None:
        self.observers = observers

    def on_tick(self, **kwargs: Any) -> None:
        for o in self.observers:
            o.on_tick(**kwargs)

    def on_summary(self, summary: dict[str, Any]) -> None:
        for o in self.observers:
            o.on_summary(summary)

    def close(self) -> None:
        errors = []
        for o in self.observers:
            try:
                o.close()
            except Exception as exc:  # noqa: BLE001 - close the others, then raise
                errors.append(exc)
        if errors:
            raise errors[0]


def recorder_for(cfg: ExperimentConfig, out_dir: Path | None, parts: SessionParts
                 ) -> TickObserver:
    """The session's end-of-tick observer: the recorder
    (:class:`~apfnav.recording.session.SessionRecorder`, ``out_dir/session.mcap``) when
    ``output.mcap`` is on (``true`` or ``failed``) and there is an output directory,
    and the live view (:class:`~apfnav.recording.live_view.LiveView`) when the world
    has a GUI; :data:`NO_RECORDER` when neither."""
    observers: list[TickObserver] = []
    view = parts.world.view if parts.world is not None else None
    if view is not None:
        from apfnav.recording.live_view import LiveView
        pred = cfg.tracking.prediction
        observers.append(LiveView(view, parts.costmap, predictor=parts.predictor,
                                  horizon_s=pred.horizon_s))
    mode = cfg.output.mcap
    if out_dir is not None and mode is not False:
        observers.append(_recorder(cfg, Path(out_dir), parts))
    if not observers:
        return NO_RECORDER
    return observers[0] if len(observers) == 1 else Observers(observers)


def _recorder(cfg: ExperimentConfig, out_dir: Path, parts: SessionParts) -> SessionRecorder:
    mode = cfg.output.mcap
    require_viz()
    from apfnav import __version__
    from apfnav.recording.session import RecordingOptions, SessionRecorder

    o, pred = cfg.output, cfg.tracking.prediction
    options = RecordingOptions(points_rate_hz=o.mcap_points_rate_hz,
                               points_max=o.mcap_points_max,
                               costmap_rate_hz=o.mcap_costmap_rate_hz,
                               predictions_rate_hz=o.mcap_predictions_rate_hz,
                               prediction_step_s=pred.step_s,
                               prediction_horizon_s=pred.horizon_s,
                               keep="failed" if mode == "failed" else "all")
    camera = parts.camera.camera_in_base if parts.camera is not None else None
    meta = {"apfnav": {"version": __version__, "config": str(cfg.source_path or ""),
                       "name": str(cfg.name or ""), "seed": str(cfg.session.seed),
                       "driver": parts.driver_name, "time": "simulated session time"}}
    return SessionRecorder(Path(out_dir) / MCAP_FILE, options, static_grid=parts.static_grid,
                           costmap=parts.costmap, planner=parts.planner,
                           camera_in_base=camera, metadata=meta,
                           predictor=parts.predictor)
