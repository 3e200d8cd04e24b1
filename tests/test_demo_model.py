"""The bundled demo model: it loads from the package, fits the size budget, and the README's main command
writes a three-sentence motion whose segments do what their sentences say."""

import json
import shlex
from pathlib import Path

import numpy as np

from t2lm_jax import cli
from t2lm_jax.files import MANIFEST
from t2lm_jax.generate import DEMO_MODEL_DIR, load_demo_model

REPO = Path(__file__).resolve().parents[1]
# The 16 families the bundled starter evaluator was trained on.
STARTER_EVALUATOR_FAMILIES = ("bow", "clap", "hop", "jump", "kick", "punch", "raise_arms", "run", "side_step",
                              "sit", "squat", "stretch", "turn", "walk", "walk_sideways", "wave")


def readme_main_command() -> list[str]:
    """The `t2lm_jax.cli generate ...` part of the README's first command, as argv."""
    text = (REPO / "README.md").read_text()
    block = text.split("```bash", 1)[1].split("```", 1)[0]
    first = [line for line in block.strip().splitlines() if line.strip()][0]
    generate = [part for part in first.split("&&") if "t2lm_jax.cli generate" in part]
    assert generate, first
    argv = shlex.split(generate[0])
    return ["t2lm"] + argv[argv.index("t2lm_jax.cli") + 1:]


def test_the_demo_model_is_small_and_complete():
    files = {path.name: path.stat().st_size for path in DEMO_MODEL_DIR.iterdir() if path.name != MANIFEST}
    assert set(files) == {"model.json", "vqvae.safetensors", "text2code.safetensors", "quality_reference.json",
                          "captions.safetensors"}
    assert sum(files.values()) < 40 * 2**20, files
    assert files["captions.safetensors"] <= 5 * 2**20, files  # what the model knows, compact
    model = load_demo_model()
    assert model.text_backbone == "minilm" and model.frames_per_code == 4
    assert model.decoder.config.input_dim == 263 and model.min_frames >= 4 and model.max_frames <= 196
    description = json.loads((DEMO_MODEL_DIR / "model.json").read_text())
    assert description["info"]["t2m_step"] > 0 and description["info"]["vqvae_step"] > 0
    index = model.caption_index  # calibrated (experiments/understanding.py) on the held-out sets
    assert index is not None and index.threshold is not None and index.calibration["met"]
    assert index.calibration["known_rate"] >= 0.95 and index.calibration["outside_rate"] >= 0.90
    assert index.calibration["outside"] >= 80 and index.captions_total > len(index.texts) > 1000


def _root_travel(joints: np.ndarray, start: int, end: int) -> float:
    """Horizontal distance (m) between the root at the first and the last frame of [start, end)."""
    return float(np.linalg.norm(joints[end - 1, 0, [0, 2]] - joints[start, 0, [0, 2]]))


def test_readme_main_command_writes_a_motion_that_follows_its_sentences(tmp_path, capsys):
    argv = readme_main_command()
    argv = [arg for arg in argv if not arg.startswith("--out=")] + [f"--out={tmp_path / 'demo'}"]
    assert cli.main(argv) == 0
    capsys.readouterr()
    out = tmp_path / "demo"
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "codes.npz", "features.npy", "joints.npy",
                                                     "motion.bvh", "motion.gif", "motion.html", "segments.json"]
    joints = np.load(out / "joints.npy")
    features = np.load(out / "features.npy")
    summary = json.loads((out / "segments.json").read_text())
    segments = summary["segments"]
    texts = [arg.split("=", 1)[1] for arg in argv if arg.startswith("--text=")]
    assert [s["text"] for s in segments] == texts and len(texts) == 3
    assert [s["known"] for s in segments] == [True] * 3  # and no "outside what this model learned" line
    assert segments[0]["start"] == 0 and segments[-1]["end"] == len(joints) == len(features)
    assert all(a["end"] == b["start"] for a, b in zip(segments, segments[1:]))
    assert joints.shape == (len(joints), 22, 3) and joints.dtype == np.float32 and np.isfinite(joints).all()
    assert features.shape == (len(joints), 263)
    # Behaviour: the walking sentence moves the body far, the in-place sentences do not; the feet stay near
    # the floor (Y up, metres).
    by_text = {s["text"]: s for s in segments}
    walking = [t for t in texts if "walk" in t]
    in_place = [t for t in texts if "walk" not in t]
    assert walking and in_place
    for text in walking:
        assert _root_travel(joints, by_text[text]["start"], by_text[text]["end"]) > 1.0, text
    for text in in_place:
        assert _root_travel(joints, by_text[text]["start"], by_text[text]["end"]) < 0.6, text
    for text in [t for t in texts if "arms up" in t]:  # both wrists go above the head
        start, end = by_text[text]["start"], by_text[text]["end"]
        assert joints[start:end, [20, 21], 1].max(axis=0).min() > joints[start:end, 15, 1].max(), text
    for text in [t for t in texts if "squat" in t]:  # the pelvis goes down well below its standing height
        start, end = by_text[text]["start"], by_text[text]["end"]
        assert joints[start:end, 0, 1].min() < 0.8 * np.median(joints[:, 0, 1]), text
    feet = joints[:, [7, 8, 10, 11], 1]
    assert np.abs(np.min(feet, axis=1)).mean() < 0.1


def test_bundled_starter_evaluator_matches_captions_to_their_motions(tmp_path):
    """The shipped starter-corpus evaluator retrieves the true motion of a caption far above chance on a
    freshly generated corpus it never saw (seed 11)."""
    from t2lm_jax.data.humanml3d import HumanML3DDataset
    from t2lm_jax.corpus.build import build_starter_corpus
    from t2lm_jax.eval.metrics import r_precision
    from t2lm_jax.evaluator.pretrained import STARTER_EVALUATOR_DIR, load_evaluator

    root = tmp_path / "starter"
    # The 16 families the bundled evaluator was trained on (a fixed list: the corpus does not grow as families
    # are added), 4 motions per unit of weight: 68 motions.
    build_starter_corpus(root, seed=11, per_family=4, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=STARTER_EVALUATOR_FAMILIES)
    dataset = HumanML3DDataset(root, split="train", normalize=False)
    rng = np.random.default_rng(0)
    records = [dataset.get(i, rng) for i in range(32)]
    evaluator = load_evaluator(STARTER_EVALUATOR_DIR)
    motions = np.zeros((32, 196, 263), np.float32)
    for row, record in enumerate(records):
        motions[row, :record.length] = record.motion
    motion_emb = evaluator.embed_motions(motions, [r.length for r in records])
    text_emb = evaluator.embed_captions([r.tokens for r in records])
    precision = r_precision(text_emb, motion_emb)
    assert float(precision.accuracy[2]) > 0.5, precision  # chance: 3/32


# What each sentence of the README's main command asks for, as the family detectors judge it.
README_EXPECTATIONS = {
    "a person raises both arms up high.": ("raise_arms", {"arms": "both", "direction": "up"}),
    "the person walks forward.": ("walk", {"direction": "forward"}),
    "a person does two deep squats.": ("squat", {"count": 2, "depth": "deep"}),
}


def test_readme_main_command_passes_the_family_detectors(tmp_path, capsys):
    """Every sentence of the README's main command, on seeds 0 and 1, is judged by the text-following detectors
    (t2lm_jax.eval.families) to do what it says, with its stated attributes."""
    from t2lm_jax.eval.families import judge
    from t2lm_jax.eval.text_following import judged_span
    from t2lm_jax.generate import Generator, Prompt

    argv = readme_main_command()
    texts = [arg.split("=", 1)[1] for arg in argv if arg.startswith("--text=")]
    lengths = [int(arg.split("=", 1)[1]) for arg in argv if arg.startswith("--length=")]
    assert set(texts) == set(README_EXPECTATIONS), "README_EXPECTATIONS must follow the README's sentences"
    generator = Generator(load_demo_model())
    for seed in (0, 1):
        motion = generator.generate([Prompt(t, n) for t, n in zip(texts, lengths)], seed=seed)
        for segment in motion.segments:
            family, expected = README_EXPECTATIONS[segment.text]
            start, end = judged_span(segment.start, segment.end, motion.num_frames)
            verdict = judge(motion.joints[start:end], family, expected)
            assert verdict.passed, (seed, segment.text, verdict.reason)
