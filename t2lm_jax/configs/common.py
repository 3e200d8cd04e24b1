"""What the config files of the training stages share: their arguments and the `optim` and `train` sections.

    from t2lm_jax.configs import common

    config.optim = common.optim(2e-4, warmup_steps=1000, decay_steps=(200_000, 250_000), grad_clip=1.0)
    config.train = common.train(300_000, log_every=100)
"""

import ml_collections

ARGS = ("paper", "tiny", "demo")  # the variants every config file's get_config(arg) knows


def check_arg(arg: str) -> str:
    """`arg` if it is one of ARGS; ValueError otherwise (ml_collections reports it with the config file)."""
    if arg not in ARGS:
        raise ValueError(f"config argument must be 'paper', 'tiny' or 'demo', got {arg!r}")
    return arg


def optim(lr: float, *, warmup_steps: int, decay_steps: tuple[int, ...], grad_clip: float,
          decay_factor: float = 0.5, weight_decay: float = 0.0) -> ml_collections.ConfigDict:
    """An `optim` section (`t2lm_jax.train.state.optimizer_from_config`): AdamW at `lr` after a linear warm-up
    of `warmup_steps`, times `decay_factor` at each of `decay_steps`; `grad_clip` 0: no clipping."""
    section = ml_collections.ConfigDict()
    section.lr = lr
    section.warmup_steps = warmup_steps
    section.decay_steps = tuple(decay_steps)
    section.decay_factor = decay_factor
    section.weight_decay = weight_decay
    section.grad_clip = grad_clip
    return section


def train(total_steps: int, *, log_every: int, eval_every: int = 5_000, checkpoint_every: int = 5_000,
          keep: int = 3, progress: bool = True) -> ml_collections.ConfigDict:
    """A `train` section (`t2lm_jax.train.loop.LoopConfig`): steps, the log / validation / checkpoint intervals,
    checkpoints kept, and the tqdm bar."""
    section = ml_collections.ConfigDict()
    section.total_steps = total_steps
    section.log_every = log_every
    section.eval_every = eval_every
    section.checkpoint_every = checkpoint_every
    section.keep = keep
    section.progress = progress
    return section
