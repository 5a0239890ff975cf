"""The learned exploration baseline (issue 17): an ANS-style global policy trained with PPO (optax)
on the jitted world, and its goal selector for the batch runner (``roomseg run --method learned``).

- ``policy``:   the network (plain JAX parameter pytree), its map-channel inputs and the goal grid;
- ``rollout``:  ``World.train_rollout``, B episodes x K decisions in one jitted call (the project's
                planner rollout nested in a ``lax.scan``);
- ``ppo``:      GAE + the clipped PPO objective with optax;
- ``train``:    ``python -m roomseg_jax.learned.train --seed 0 --minutes M --out DIR [--resume CKPT]``;
- ``weights_io``: shipped weights (``weights/``, sha256 manifest) and checkpoints;
- ``selector``: ``LearnedSelector`` / ``make_factory`` (the runner's GoalSelector);
- ``bench``:    env steps/s of the training rollout.

Layering: imports ``kernels``, ``sim``, ``explore`` (navigate, types) and ``baselines.exploration`` (free-space
components as room labels); ``methods`` imports it lazily.
"""
