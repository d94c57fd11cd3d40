"""Progress bars on stderr (tqdm): a session's simulated seconds."""

from __future__ import annotations

import sys


def progress_bar(total_s: float, enabled: bool = True):
    """A tqdm bar over simulated seconds with rtf and distance to goal."""
    from tqdm import tqdm

    class _Bar:
        def __init__(self) -> None:
            self.bar = tqdm(total=round(total_s, 1), unit="sim s", file=sys.stderr,
                            disable=not enabled, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s {postfix}")
            self._last = 0.0

        def update_to(self, t: float, rtf: float, dist_m: float) -> None:
            if t - self._last >= 0.5 or t >= total_s:
                self.bar.update(round(min(t, total_s) - self.bar.n, 1))
                self.bar.set_postfix_str(f"rtf {rtf:.2f}, goal {dist_m:.2f} m", refresh=False)
                self._last = t

        def close(self) -> None:
            self.bar.close()

    return _Bar()
