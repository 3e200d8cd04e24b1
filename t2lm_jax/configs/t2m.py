"""Text-to-code configs: `paper` (T2LM's text encoder: H1 and H2 of 3 layers, 16 heads, inner 2048, width 512,
AdamW lr 3e-4 with x0.5 step decay, batch 128), `tiny` (a CPU smoke run) and `demo` (the bundled demo model,
trained on the starter corpus on a laptop CPU; H1 also attends to the 32 first MiniLM token states).

    t2lm train --config=t2m:tiny --workdir=W --config.vqvae_workdir=V

The number of books, the codebook size and l come from the VQ-VAE run in `vqvae_workdir`; the text width from
the backbone; the longest code sequence from data.max_frames / l.
"""

import ml_collections

from t2lm_jax.configs import common


def get_config(arg: str = "paper") -> ml_collections.ConfigDict:
    common.check_arg(arg)
    config = ml_collections.ConfigDict()
    config.stage = "t2m"
    config.seed = 0
    config.vqvae_workdir = ""  # required: a finished `t2lm train --config=vqvae` run

    config.data = ml_collections.ConfigDict()
    config.data.root = "data/starter"
    config.data.train_split = "train"
    config.data.val_split = "val"
    config.data.max_frames = 196  # HumanML3D's longest training window; 49 code steps at l = 4
    config.data.batch_size = 128
    config.data.val_items = 1024

    config.codes = ml_collections.ConfigDict()
    config.codes.offsets = (0, 2)  # start frames of the encoded windows (augmented variants)
    config.codes.mirror = True  # also the mirrored motions, with left/right swapped in their captions

    config.text = ml_collections.ConfigDict()
    config.text.backbone = "minilm"  # or "clip:/path/to/clip-vit-base-patch32" (see t2lm_jax.text.select)
    config.text.cache_dir = ""  # default: t2lm_jax.text.default_cache_dir()
    # Token states of the backbone that H1 attends to besides the pooled embedding (0: the paper's design,
    # the pooled embedding only). Sentences longer than this many tokens are truncated.
    config.text.tokens = 0

    config.model = ml_collections.ConfigDict()
    config.model.width = 512
    config.model.h1_layers = 3
    config.model.h2_layers = 3
    config.model.num_heads = 16
    config.model.mlp_dim = 2048
    config.model.dropout = 0.1
    config.model.input_dropout = 0.1

    config.corruption = ml_collections.ConfigDict()
    config.corruption.prob = 0.5  # T2M-GPT's pkeep = 0.5: half of the input code steps replaced at random
    config.corruption.uniform = False  # True: the probability is drawn uniformly in [0, prob) per batch

    config.optim = common.optim(3e-4, warmup_steps=1000, decay_steps=(100_000, 130_000), grad_clip=1.0)
    config.train = common.train(150_000, log_every=100)

    if arg == "tiny":
        config.data.update(batch_size=16, val_items=64)
        config.codes.offsets = (0,)
        config.model.update(width=32, h1_layers=1, h2_layers=1, num_heads=4, mlp_dim=64)
        config.optim.update(lr=1e-3, warmup_steps=10, decay_steps=(80,))
        config.train.update(total_steps=100, log_every=20, eval_every=50, checkpoint_every=50)
    elif arg == "demo":
        config.text.tokens = 32  # every starter caption fits (the longest has 29 MiniLM tokens)
        config.data.batch_size = 64
        config.model.update(width=128, num_heads=8, mlp_dim=512)
        config.optim.update(lr=5e-4, warmup_steps=200, decay_steps=(2_750, 4_500))
        # keep: every checkpoint, so that earlier steps can be exported and compared
        config.train.update(total_steps=5_500, eval_every=1_000, checkpoint_every=500, keep=16)
    return config
