"""VQ-VAE configs: `paper` (T2LM: K=2 books of C=256, d=512, l=4), `tiny` (a CPU smoke run) and `demo` (the
bundled demo model's VQ-VAE: width and d 128, K=2 books of C=256, the pose and trajectory terms, 6000 steps on a laptop CPU).

    t2lm train --config=vqvae:tiny --workdir=W [--config.model.width=128 ...]
    transition-latents ablation: [--config.transition.num_latents=4 --config.transition.prob=0.5]
"""

import ml_collections

from t2lm_jax.configs import common


def get_config(arg: str = "paper") -> ml_collections.ConfigDict:
    common.check_arg(arg)
    config = ml_collections.ConfigDict()
    config.stage = "vqvae"
    config.seed = 0

    config.data = ml_collections.ConfigDict()
    config.data.root = "data/starter"
    config.data.train_split = "train"
    config.data.val_split = "val"
    config.data.window = 64  # frames per training crop (T2M-GPT: 64)
    config.data.batch_size = 128
    config.data.speed_min = 0.8  # linear-interpolation time resampling factor range
    config.data.speed_max = 1.25
    config.data.mirror_prob = 0.5
    config.data.val_items = 256

    config.model = ml_collections.ConfigDict()
    config.model.input_dim = 263
    config.model.width = 512
    config.model.code_dim = 512
    config.model.depth = 3
    config.model.dilation_growth = 3
    config.model.down_levels = 2

    config.quantizer = ml_collections.ConfigDict()
    config.quantizer.num_books = 2
    config.quantizer.codebook_size = 256
    config.quantizer.beta = 0.02
    # T2M-GPT's EMA codebook updates with dead-code reset. False: the codebook term ||sg[z] - z_q||^2
    # learned by the optimizer (on the starter corpus at tiny scale its loss diverged within 150 steps).
    config.quantizer.ema = True
    config.quantizer.ema_decay = 0.99

    # Ablation (T2LM, "transition latents"): num_latents = n > 0 learns n transition vectors; during training
    # each sequence, with probability prob, has n consecutive quantized latents at a random start replaced by
    # them (the reconstruction target stays the original motion). 0 = the standard VQ-VAE. The paper tried
    # n = 2, 4, 6 and found plain concatenation better.
    config.transition = ml_collections.ConfigDict()
    config.transition.num_latents = 0
    config.transition.prob = 0.5

    config.loss = ml_collections.ConfigDict()
    config.loss.kind = "l1"  # or "smooth_l1"
    config.loss.features = 1.0
    config.loss.joints = 1.0
    config.loss.velocity = 0.5
    # Mean squared error of root-aligned joint positions (m²; the body pose without the root trajectory):
    # keeps rare poses (one raised arm) from collapsing to the common one under L1. 0: T2M-GPT's loss.
    config.loss.pose = 0.0
    # Mean squared error of the root's integrated heading (rad) and x, z path (m): keeps turns from shrinking
    # (360 degrees decoded as 310) when small per-frame errors of the rotation velocity add up. 0: off.
    config.loss.trajectory = 0.0

    config.optim = common.optim(2e-4, warmup_steps=1000, decay_steps=(200_000, 250_000), grad_clip=1.0)
    config.train = common.train(300_000, log_every=100)

    if arg == "tiny":
        config.data.update(batch_size=32, val_items=64)
        config.model.update(width=64, code_dim=64, depth=2)
        config.quantizer.codebook_size = 64
        config.optim.update(lr=1e-3, warmup_steps=50, decay_steps=(800,))
        config.train.update(total_steps=1000, log_every=50, eval_every=250, checkpoint_every=250)
    elif arg == "demo":
        config.data.update(batch_size=64, val_items=64)
        config.model.update(width=128, code_dim=128)
        config.loss.pose = 200.0  # without it one-arm motions decode with both arms hanging
        config.loss.trajectory = 1.0  # without it turns decode short (360 degrees as about 310)
        config.optim.update(lr=5e-4, warmup_steps=200, decay_steps=(4_500,))
        config.train.update(total_steps=6_000, eval_every=1_000, checkpoint_every=500)
    return config
