"""The config files of the training stages, shipped with the package (ml_collections `get_config(arg)`, arg
`paper`, `tiny` or `demo`):

  vqvae.py      the VQ-VAE               t2lm train --config=vqvae:tiny --workdir=W
  t2m.py        the text-to-code model   t2lm train --config=t2m:tiny --workdir=W2 --config.vqvae_workdir=W
  evaluator.py  Guo et al.'s evaluator   t2lm train --config=evaluator:tiny --workdir=W3
  common.py     what they share: the arguments, the `optim` and `train` sections

`--config=FILE:ARG` takes such a name (`vqvae` or `vqvae.py`, from any working directory) or the path of a
config file (`path/to/my_vqvae.py:tiny`; `t2lm_jax.train.config_files`). In Python:
`from t2lm_jax.configs import vqvae; vqvae.get_config("tiny")`.
"""

CONFIG_NAMES = ("vqvae", "t2m", "evaluator")  # the config files `--config=NAME:ARG` finds in this folder
