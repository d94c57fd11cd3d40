"""The stages of a drive session, in the order :class:`apfnav.session.Session` runs
them each control tick.

========== ================================ ===========================================
stage      input -> output                  what it does
========== ================================ ===========================================
step       Command -> Tick                  send the last command, advance the base one
                                            control period, read wheel feedback,
                                            integrate odometry, keep the session clock
sense      Tick -> Perception | None        a due depth frame back-projected with the
                                            *believed* pose, split into floor and
                                            obstacle-band points
track      Perception -> TrackingOut        detections not explained by the costmap,
                                            Kalman multi-target tracker update
map        Perception, TrackingOut -> None  mark / clear the costmap, movers left out
avoid      Tick, TrackingOut -> Prediction  the predictor learns; the earliest predicted
                                            collision on the planned path; speed scale
                                            or a local replan (the source paper's two
                                            actions)
plan       Tick -> PlanState                global replanning on the triggers
control    Tick, PlanState -> Command       bumper reflex or the local controller
========== ================================ ===========================================

Each stage is one class with a ``run`` method taking and returning the typed
values of :mod:`apfnav.stages.types`; each holds only its own state. To add a
stage, write its class here and call it in :meth:`apfnav.session.Session._tick`
at its place in the chain (see docs/architecture.md).
"""
