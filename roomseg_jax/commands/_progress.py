"""The progress bar of ``roomseg run`` / ``demo``: episodes finished, and the agent-steps taken so far."""

from __future__ import annotations

import sys


class EpisodeBar:
    """A tqdm bar over episodes with the agent-steps as its postfix. Called as the runner's
    ``progress(episodes, steps=0)``: ``episodes`` finished since the last call, ``steps`` the
    agent-steps (moves and scan turns of every live agent) since the last call."""

    def __init__(self, total: int, done: int = 0, disable: bool = False, file=None):
        from tqdm import tqdm
        self.bar = tqdm(total=total, initial=done, unit="episode", desc="episodes", file=file or sys.stderr,
                        disable=disable)
        self.steps = 0

    def __call__(self, episodes: int = 1, steps: int = 0) -> None:
        if steps:
            self.steps += int(steps)
            self.bar.set_postfix_str(f"{self.steps:,} steps", refresh=not episodes)   # update() redraws
        if episodes:
            self.bar.update(episodes)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.bar.close()
        return False
