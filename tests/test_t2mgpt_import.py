"""`t2lm import --t2mgpt_vq`: a T2M-GPT VQ-VAE checkpoint (here: the test-only PyTorch statement of its layout,
random weights) becomes a project VQ-VAE run that encodes and decodes as the PyTorch model does, and that the
text-to-code stage, export and generate accept with one book (K = 1)."""

from __future__ import annotations

import jax
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from t2lm_jax import cli  # noqa: E402
from t2lm_jax.configs import t2m as t2m_configs  # noqa: E402
from t2lm_jax.corpus.build import build_starter_corpus  # noqa: E402
from t2lm_jax.generate import Generator, Prompt  # noqa: E402
from t2lm_jax.train import text2code as stage  # noqa: E402
from t2mgpt_reference import HumanVQVAE  # noqa: E402

SHAPE = dict(input_dim=263, width=32, code_dim=16, codebook_size=24, levels=2, depth=2, growth=3)
# The corpus' families: a fixed list, so that the corpus does not grow as families are added.
CORPUS_FAMILIES = ("walk", "run", "jump", "turn", "squat", "sit", "wave", "clap")


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    base = tmp_path_factory.mktemp("t2mgpt")
    root = base / "starter"
    build_starter_corpus(root, seed=5, per_family=4, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)
    torch.manual_seed(0)
    reference = HumanVQVAE(**SHAPE)
    with torch.no_grad():
        for parameter in reference.parameters():
            parameter.add_(0.05 * torch.randn_like(parameter))  # biases away from their init
    checkpoint = base / "net_last.pth"
    torch.save({"net": reference.state_dict()}, checkpoint)
    out = base / "vq"
    assert cli.main(["t2lm", "import", f"--t2mgpt_vq={checkpoint}", f"--data={root}", f"--out={out}"]) == 0
    return {"base": base, "root": root, "checkpoint": checkpoint, "out": out, "reference": reference.vqvae.eval()}


def test_the_run_encodes_and_decodes_as_t2mgpt(imported):
    run = stage.load_vqvae_run(imported["out"])
    assert run.vqvae.quantizer.num_books == 1 and run.vqvae.quantizer.codebook_size == 24
    assert (run.vqvae.model.width, run.vqvae.model.code_dim, run.vqvae.model.depth) == (32, 16, 2)
    rng = np.random.default_rng(1)
    motion = rng.normal(size=(3, 48, 263)).astype(np.float32)
    with torch.no_grad():
        want_codes = imported["reference"].encode(torch.from_numpy(motion)).numpy()
        codes = rng.integers(0, 24, size=(2, 12))
        want = imported["reference"].decode(torch.from_numpy(codes)).numpy()
    np.testing.assert_array_equal(run.encode(motion)[..., 0], want_codes)
    decoded = np.asarray(run.vqvae.decode(run.params, run.extra, jax.numpy.asarray(codes[..., None])))
    assert decoded.shape == want.shape == (2, 48, 263)
    np.testing.assert_allclose(decoded, want, atol=1e-5, rtol=0)
    # The bound decoder (raw features: de-normalised with the data's Mean/Std) agrees too.
    features, _ = run.decoder.decode([codes[0][:, None]], "concat")
    np.testing.assert_allclose(features, want[0] * run.std + run.mean, atol=1e-4, rtol=1e-5)


def test_text_to_code_export_and_generate_take_one_book(imported, capsys):
    config = t2m_configs.get_config("tiny")
    config.data.root = str(imported["root"])
    config.vqvae_workdir = str(imported["out"])
    config.data.max_frames = 96
    config.train.update(total_steps=4, log_every=2, eval_every=4, checkpoint_every=4, progress=False)
    workdir = imported["base"] / "t2m"
    state = stage.train_and_evaluate(config, workdir)
    assert int(state.step) == 4
    model_dir = stage.export_model(workdir, imported["base"] / "model")
    generator = Generator.load(model_dir)
    step = generator.model.frames_per_code  # the shortest length the model allows (from its corpus), whole codes
    short = -(-max(40, generator.model.min_frames) // step) * step
    motion = generator.generate([Prompt("a person walks forward", 48), Prompt("then jumps", short)], seed=0)
    assert motion.joints.shape == (48 + short, 22, 3) and all(codes.shape[1] == 1 for codes in motion.codes)
    assert np.isfinite(motion.joints).all()


@pytest.mark.parametrize("what,message", [
    ("missing", "no such file"),
    ("not_torch", "cannot be read as a PyTorch checkpoint"),
    ("other_state", "not a T2M-GPT VQ-VAE checkpoint"),
    ("out_exists", "holds files t2lm did not write"),
    ("no_data", "Mean.npy"),
])
def test_bad_input_is_one_line_and_writes_nothing(imported, tmp_path, capsys, what, message):
    checkpoint, root, out = imported["checkpoint"], imported["root"], tmp_path / "vq"
    if what == "missing":
        checkpoint = tmp_path / "nowhere.pth"
    elif what == "not_torch":
        checkpoint = tmp_path / "text.pth"
        checkpoint.write_text("not a checkpoint")
    elif what == "other_state":
        checkpoint = tmp_path / "other.pth"
        torch.save({"net": {"transformer.weight": torch.zeros(2)}}, checkpoint)
    elif what == "out_exists":
        out.mkdir()
        (out / "keep.txt").write_text("x")
    elif what == "no_data":
        root = tmp_path / "empty"
        root.mkdir()
    code = cli.main(["t2lm", "import", f"--t2mgpt_vq={checkpoint}", f"--data={root}", f"--out={out}"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1, err
    if what == "out_exists":
        assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    else:
        assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".vq")]
