"""Benchmark: what the MCAP recording (output.mcap) costs on the demo session.

Runs the demo session in pairs, without and with ``output.mcap: true`` (the
order alternating within the pairs, both writing log.jsonl and summary.json,
no picture), and reports

* ``wall_ratio``: median over pairs of wall(with) / wall(without) (target <= 1.15);
* ``recorder_share``: the time spent inside the recorder's calls over the
  session's wall time (the same cost measured directly, less noisy on a shared
  machine than the ratio of two runs);
* ``recorder_ms_per_tick`` and ``mb_per_sim_min`` (file size per simulated minute),
  and the per-topic message counts and bytes of the last recording.

    python benchmarks/recording.py [--quick] [--pairs N] [--json FILE]

``--quick``: the Kinect at 160x120, a 10 s timeout, 2 pairs (default: 320x240,
the config's timeout, 3 pairs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(ROOT))


class _Timed:
    """Forwards a session's observer calls and adds up the wall time spent in them."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.s = 0.0

    def _call(self, name: str, *a, **k):
        t0 = time.perf_counter()
        try:
            return getattr(self.inner, name)(*a, **k)
        finally:
            self.s += time.perf_counter() - t0

    def on_tick(self, **k) -> None:
        self._call("on_tick", **k)

    def on_summary(self, summary: dict) -> None:
        self._call("on_summary", summary)

    def close(self) -> None:
        self._call("close")


def _session(config: Path, overrides: list[str], out: Path, record: bool) -> dict:
    from apfnav import recording
    from apfnav.config import load_config
    from apfnav.session import Session

    cfg = load_config(config, [*overrides, f"output.mcap={'true' if record else 'false'}"])
    real = recording.recorder_for
    timers: list[_Timed] = []

    def timed_recorder(*a, **k):
        timers.append(_Timed(real(*a, **k)))
        return timers[-1]

    recording.recorder_for = timed_recorder
    try:
        s = Session(cfg, out, progress=False).run().summary
    finally:
        recording.recorder_for = real
    path = out / "session.mcap"
    return {"wall_s": s["wall_s"], "time_s": s["time_s"], "ticks": s["ticks"],
            "end_reason": s["end_reason"], "recorder_s": timers[0].s,
            "bytes": path.stat().st_size if path.exists() else 0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="160x120 Kinect, 10 s, 2 pairs")
    ap.add_argument("--pairs", type=int, default=None)
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "demo.yaml")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args(argv)
    overrides = ["output.plot=false", *args.overrides]
    if args.quick:
        overrides = ["robot.kinect.width=160", "robot.kinect.height=120",
                     "session.timeout_s=10", *overrides]
    else:
        overrides = ["robot.kinect.width=320", "robot.kinect.height=240", *overrides]
    pairs = args.pairs or (2 if args.quick else 3)

    from apfnav.recording import reader

    rows = []
    with tempfile.TemporaryDirectory(prefix="apfnav-rec-bench-") as tmp:
        for i in range(pairs):
            order = (False, True) if i % 2 == 0 else (True, False)
            res = {rec: _session(args.config, overrides, Path(tmp) / f"{i}-{int(rec)}", rec)
                   for rec in order}
            rows.append(res)
            w0, w1 = res[False], res[True]
            print(f"pair {i + 1}: without {w0['wall_s']:.1f} s, with {w1['wall_s']:.1f} s "
                  f"(ratio {w1['wall_s'] / w0['wall_s']:.3f}); recorder {w1['recorder_s']:.2f} s"
                  f" = {w1['recorder_s'] / w1['wall_s']:.1%} of its run; "
                  f"{w1['bytes'] / 1e6:.2f} MB for {w1['time_s']:.1f} s", flush=True)
        last = Path(tmp) / f"{pairs - 1}-1" / "session.mcap"
        counts = reader.message_counts(last)
        sizes: dict[str, int] = {}
        from mcap.reader import make_reader
        with open(last, "rb") as fh:
            for _s, ch, msg in make_reader(fh).iter_messages():
                sizes[ch.topic] = sizes.get(ch.topic, 0) + len(msg.data)

    ratios = [r[True]["wall_s"] / r[False]["wall_s"] for r in rows]
    with_ = [r[True] for r in rows]
    result = {
        "config": str(args.config), "quick": args.quick, "pairs": pairs,
        "overrides": overrides,
        "wall_ratio_median": statistics.median(ratios), "wall_ratios": ratios,
        "recorder_share_median": statistics.median(w["recorder_s"] / w["wall_s"] for w in with_),
        "recorder_ms_per_tick": statistics.median(1e3 * w["recorder_s"] / w["ticks"]
                                                  for w in with_),
        "mb_per_sim_min": statistics.median(w["bytes"] / 1e6 / (w["time_s"] / 60.0)
                                            for w in with_),
        "sim_time_s": with_[-1]["time_s"], "end_reason": with_[-1]["end_reason"],
        "messages": counts, "uncompressed_bytes": sizes,
        "file_bytes": with_[-1]["bytes"],
    }
    print(f"\n{'figure':<28}{'value':>12}")
    print(f"{'wall ratio (median)':<28}{result['wall_ratio_median']:>12.3f}   target <= 1.15")
    print(f"{'recorder share of wall':<28}{result['recorder_share_median']:>12.1%}")
    print(f"{'recorder ms per tick':<28}{result['recorder_ms_per_tick']:>12.2f}")
    print(f"{'MB per simulated minute':<28}{result['mb_per_sim_min']:>12.2f}")
    print(f"\n{'topic':<18}{'messages':>10}{'raw kB':>10}")
    for topic in sorted(counts, key=lambda t: -sizes.get(t, 0)):
        print(f"{topic:<18}{counts[topic]:>10}{sizes.get(topic, 0) / 1e3:>10.1f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
