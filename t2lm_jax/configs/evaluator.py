"""Evaluator configs (Guo et al.'s text-motion matching networks): `paper` (the reference's settings, from
text-to-motion options/train_options.py TrainDecompOptions / TrainTexMotMatchOptions), `tiny` (a CPU smoke
run) and `demo` (a small evaluator for the starter corpus that trains in minutes on a laptop CPU).

    t2lm train --config=evaluator:tiny --workdir=W [--config.data.root=DIR ...]
    official GloVe vectors instead of MiniLM's static ones: --config.words.source=/path/to/glove

Phase 1 (`decomp`, in W/decomp) pretrains the movement encoder as an autoencoder; phase 2 (`train`, in W)
trains the text and motion encoders with the contrastive loss, movement encoder frozen. The evaluator folder
for the evaluation protocols is W/evaluator (`t2lm_jax.evaluator.pretrained.load_evaluator`).
"""

import ml_collections

from t2lm_jax.configs import common


def get_config(arg: str = "paper") -> ml_collections.ConfigDict:
    common.check_arg(arg)
    config = ml_collections.ConfigDict()
    config.stage = "evaluator"
    config.seed = 0

    config.data = ml_collections.ConfigDict()
    config.data.root = "data/starter"
    config.data.train_split = "train"
    config.data.val_split = "val"
    config.data.joints_num = 22  # 21 for KIT-ML (251-d features)
    config.data.feat_bias = 5.0  # evaluator normalisation: root and foot-contact std divided by it
    config.data.max_motion_length = 196  # motions are zero-padded to this many frames
    config.data.batch_size = 32
    # The reference loader shortens a window by one unit (4 frames) with probability 1/3 ("double" coin).
    config.data.shorten_prob = 1.0 / 3.0

    config.words = ml_collections.ConfigDict()
    # "minilm": static MiniLM token embeddings (384-d) of the train split's caption words, offline.
    # The reference uses GloVe 300-d: a folder holding our_vab_data.npy / our_vab_words.pkl / our_vab_idx.pkl.
    config.words.source = "minilm"
    config.words.max_text_len = 20  # tokens per caption (plus sos/eos)

    config.model = ml_collections.ConfigDict()
    config.model.dim_movement_enc_hidden = 512
    config.model.dim_movement_dec_hidden = 512
    config.model.dim_movement_latent = 512
    config.model.dim_motion_hidden = 1024
    config.model.dim_text_hidden = 512
    config.model.dim_coemb_hidden = 512
    config.model.unit_length = 4

    # Phase 1: movement autoencoder (reference: Adam lr 1e-4, batch 128, 40-frame windows, 270 epochs over
    # every window start, i.e. about 18k iterations an epoch on HumanML3D's train split, ~5M in all).
    config.decomp = ml_collections.ConfigDict()
    config.decomp.steps = 5_000_000  # 0: no pretraining (the movement encoder stays at its initialisation)
    config.decomp.window = 40
    config.decomp.batch_size = 128
    # grad_clip 0: none (the reference's clipping is commented out)
    config.decomp.update(common.optim(1e-4, warmup_steps=0, decay_steps=(), grad_clip=0.0))
    config.decomp.lambda_sparsity = 0.001
    config.decomp.lambda_smooth = 0.001
    config.decomp.val_items = 1024  # validation windows
    config.decomp.log_every = 50
    config.decomp.eval_every = 50_000
    config.decomp.checkpoint_every = 50_000

    # Phase 2: matching.
    config.match = ml_collections.ConfigDict()
    config.match.freeze_movement = True  # False: train the movement encoder jointly (ablation)

    config.loss = ml_collections.ConfigDict()
    config.loss.margin = 10.0  # reference: --negative_margin 10
    config.loss.exclude_same_text = False  # True: no negative pair between identical captions

    # Reference: Adam lr 1e-4 per encoder, constant; clip_grad_norm_(0.5) per encoder.
    config.optim = common.optim(1e-4, warmup_steps=0, decay_steps=(), grad_clip=0.5)

    config.eval = ml_collections.ConfigDict()
    config.eval.pool_size = 32  # R-precision pools (1 true motion + 31 others)
    config.eval.max_items = 4096  # validation rows (one per entry)

    # Reference: 300 epochs at batch 32 (about 730 iterations an epoch on HumanML3D's train split).
    config.train = common.train(219_000, log_every=50)

    if arg == "tiny":
        config.data.batch_size = 16
        config.model.update(dim_movement_enc_hidden=32, dim_movement_dec_hidden=32, dim_movement_latent=32,
                            dim_motion_hidden=32, dim_text_hidden=32, dim_coemb_hidden=32)
        config.decomp.update(steps=20, batch_size=16, lr=1e-3, val_items=32, log_every=10, eval_every=0,
                             checkpoint_every=20)
        config.optim.lr = 1e-3
        config.eval.max_items = 64
        config.train.update(total_steps=40, log_every=10, eval_every=20, checkpoint_every=20)
    elif arg == "demo":
        config.model.update(dim_movement_enc_hidden=128, dim_movement_dec_hidden=128, dim_movement_latent=128,
                            dim_motion_hidden=128, dim_text_hidden=128, dim_coemb_hidden=128)
        config.decomp.update(steps=1_000, batch_size=64, lr=1e-3, val_items=512, log_every=100, eval_every=500,
                             checkpoint_every=500)
        config.optim.lr = 5e-4
        config.eval.max_items = 1024
        config.train.update(total_steps=3_000, log_every=100, eval_every=500, checkpoint_every=500)
    return config
