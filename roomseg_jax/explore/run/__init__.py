"""The batch runner (paper Sec. IV): the loop over scan rounds, the episode record and its
finish, batch compaction (slots), the batch axis over the local devices (sharding), the replay
video and the run's files (outputs)."""

from roomseg_jax.explore.run.episode import Episode, finish
from roomseg_jax.explore.run.replay import Replay
from roomseg_jax.explore.run.runner import BatchRunner
from roomseg_jax.explore.run.scenes import scene_info

__all__ = ["Episode", "finish", "Replay", "BatchRunner", "scene_info"]
