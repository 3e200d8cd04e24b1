"""`python3 -m t2lm_jax` and the `t2lm` console script: the CLI (`t2lm_jax.cli`), with stop signals handled
from the first line (`t2lm_jax.interrupts.exit_on_stop_signals`)."""

from t2lm_jax.interrupts import exit_on_stop_signals


def run() -> None:
    exit_on_stop_signals()
    from t2lm_jax.cli import run as run_cli

    run_cli()


if __name__ == "__main__":
    run()
