"""The Flax Guo et al. evaluator against a PyTorch statement, checkpoint import, and the word vectors."""

from __future__ import annotations

import importlib
import json
import pickle
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.evaluator import convert
from t2lm_jax.evaluator.model import EvaluatorConfig, embed_motions, embed_texts, init_evaluator, parameter_shapes
from t2lm_jax.evaluator.word_vectors import POS_CATEGORIES, VIP_WORDS, WordVectorizer, pos_category

SMALL = EvaluatorConfig(dim_movement_enc_hidden=24, dim_movement_latent=20, dim_motion_hidden=28,
                        dim_coemb_hidden=12, dim_text_hidden=16, dim_word=10)
TOLERANCE = 1e-5

# Mixed motion lengths: multiples of 4, odd ones, the shortest allowed (4) and the full padded length.
MOTION_LENGTHS = np.array([53, 47, 13, 4, 33, 22, 50, 7])
MOTION_FRAMES = 53
# Sentence lengths (steps incl. sos/eos) from 1 to the full 22.
SENTENCE_LENGTHS = np.array([22, 9, 3, 15, 1, 21, 5, 12])


@pytest.fixture(scope="module")
def torch_reference():
    pytest.importorskip("torch")
    return importlib.import_module("torch_evaluator_reference")


@pytest.fixture(scope="module")
def small_params():
    return init_evaluator(SMALL, jax.random.key(0))


def _random_motions(config, lengths, frames, seed):
    """Random motions [B, frames, dim_pose], zero past each length (as the reference pipelines pad)."""
    rng = np.random.default_rng(seed)
    motions = rng.normal(size=(len(lengths), frames, config.dim_pose)).astype(np.float32)
    for index, length in enumerate(lengths):
        motions[index, length:] = 0.0
    return motions


def _random_texts(config, lengths, seed):
    rng = np.random.default_rng(seed)
    word_embs = rng.normal(size=(len(lengths), config.text_steps, config.dim_word)).astype(np.float32)
    categories = rng.integers(0, config.dim_pos_ohot, size=(len(lengths), config.text_steps))
    pos_onehot = np.eye(config.dim_pos_ohot, dtype=np.float32)[categories]
    return word_embs, pos_onehot


def _converted(torch_reference, config, tmp_path, seed):
    modules = torch_reference.build_torch_evaluator(config, seed)
    path = tmp_path / "finest.tar"
    torch_reference.save_official_layout(modules, path)
    loaded_config, params = convert.load_official_evaluator(path)
    return modules, path, loaded_config, params


def _max_differences(torch_reference, modules, config, params, motion_lengths, sentence_lengths, frames):
    import torch

    motions = _random_motions(config, motion_lengths, frames, seed=1)
    word_embs, pos_onehot = _random_texts(config, sentence_lengths, seed=2)
    torch_motion = torch_reference.torch_motion_embeddings(
        modules, torch.from_numpy(motions), torch.from_numpy(motion_lengths)).numpy()
    torch_text = torch_reference.torch_text_embeddings(
        modules, torch.from_numpy(word_embs), torch.from_numpy(pos_onehot), torch.from_numpy(sentence_lengths)).numpy()
    flax_motion = np.asarray(embed_motions(config, params, motions, motion_lengths))
    flax_text = np.asarray(embed_texts(config, params, word_embs, pos_onehot, sentence_lengths))
    assert flax_motion.shape == (len(motion_lengths), config.dim_coemb_hidden)
    assert flax_text.shape == (len(sentence_lengths), config.dim_coemb_hidden)
    # The embeddings are O(1): an absolute tolerance is meaningful.
    assert np.abs(torch_motion).max() > 0.1 and np.abs(torch_text).max() > 0.1
    return np.abs(flax_motion - torch_motion).max(), np.abs(flax_text - torch_text).max()


def test_small_widths_match_torch_on_mixed_lengths(torch_reference, tmp_path):
    modules, _, config, params = _converted(torch_reference, SMALL, tmp_path, seed=0)
    assert config == SMALL
    motion_diff, text_diff = _max_differences(torch_reference, modules, config, params, MOTION_LENGTHS,
                                              SENTENCE_LENGTHS, MOTION_FRAMES)
    print(f"small widths: max |flax - torch| motion {motion_diff:.3g}, text {text_diff:.3g}")
    assert motion_diff <= TOLERANCE
    assert text_diff <= TOLERANCE


def test_official_widths_convert_and_match_torch(torch_reference, tmp_path):
    modules, _, config, params = _converted(torch_reference, EvaluatorConfig(), tmp_path, seed=3)
    assert config == EvaluatorConfig()  # widths inferred from the tensors: 263, 512, 512, 1024, 512, 512, 300, 15
    assert params["motion_encoder"]["gru"]["hidden_kernel"].shape == (2, 3, 1024, 1024)
    assert params["movement_encoder"]["conv_0"]["kernel"].shape == (4, 259, 512)
    motion_diff, text_diff = _max_differences(torch_reference, modules, config, params, np.array([40, 29, 17, 6]),
                                              np.array([22, 9, 5, 14]), 40)
    print(f"official widths: max |flax - torch| motion {motion_diff:.3g}, text {text_diff:.3g}")
    assert motion_diff <= TOLERANCE
    assert text_diff <= TOLERANCE


def test_padding_content_and_batch_order_do_not_change_embeddings(small_params):
    params = small_params
    motions = _random_motions(SMALL, MOTION_LENGTHS, MOTION_FRAMES, seed=4)
    reference = np.asarray(embed_motions(SMALL, params, motions, MOTION_LENGTHS))

    garbage = motions.copy()
    for index, length in enumerate(MOTION_LENGTHS):
        garbage[index, length:] = 100.0
    np.testing.assert_allclose(embed_motions(SMALL, params, garbage, MOTION_LENGTHS), reference, atol=1e-6)

    order = np.array([3, 0, 7, 1, 6, 2, 5, 4])
    permuted = np.asarray(embed_motions(SMALL, params, motions[order], MOTION_LENGTHS[order]))
    np.testing.assert_allclose(permuted, reference[order], atol=1e-6)

    # One motion alone equals its row of the batch once 3 zero frames follow it: the conv receptive field of
    # the last motion-encoder step reaches frame 4 * (length // 4) + 2 (see `embed_motions`).
    for index in (1, 2, 7):
        length = MOTION_LENGTHS[index]
        alone = embed_motions(SMALL, params, motions[index:index + 1, :length + 3], MOTION_LENGTHS[index:index + 1])
        np.testing.assert_allclose(np.asarray(alone)[0], reference[index], atol=1e-6)

    word_embs, pos_onehot = _random_texts(SMALL, SENTENCE_LENGTHS, seed=5)
    texts = np.asarray(embed_texts(SMALL, params, word_embs, pos_onehot, SENTENCE_LENGTHS))
    shuffled_padding = word_embs.copy()
    for index, length in enumerate(SENTENCE_LENGTHS):
        shuffled_padding[index, length:] = -7.0
    np.testing.assert_allclose(embed_texts(SMALL, params, shuffled_padding, pos_onehot, SENTENCE_LENGTHS), texts,
                               atol=1e-6)


def test_jit_inside_caller_and_dropout_training_path(small_params):
    params = small_params
    motions = _random_motions(SMALL, MOTION_LENGTHS, MOTION_FRAMES, seed=6)
    lengths = jnp.asarray(MOTION_LENGTHS)
    eval_embeddings = np.asarray(embed_motions(SMALL, params, motions, MOTION_LENGTHS))

    jitted = jax.jit(lambda p, m, l: embed_motions(SMALL, p, m, l))
    np.testing.assert_allclose(jitted(params, motions, lengths), eval_embeddings, atol=1e-6)

    with pytest.raises(T2LMError, match="dropout_rng"):
        embed_motions(SMALL, params, motions, MOTION_LENGTHS, deterministic=False)
    train_a = embed_motions(SMALL, params, motions, MOTION_LENGTHS, deterministic=False,
                            dropout_rng=jax.random.key(2))
    train_b = embed_motions(SMALL, params, motions, MOTION_LENGTHS, deterministic=False,
                            dropout_rng=jax.random.key(2))
    train_c = embed_motions(SMALL, params, motions, MOTION_LENGTHS, deterministic=False,
                            dropout_rng=jax.random.key(3))
    np.testing.assert_array_equal(train_a, train_b)
    assert np.abs(np.asarray(train_a) - eval_embeddings).max() > 1e-3
    assert np.abs(np.asarray(train_a) - np.asarray(train_c)).max() > 1e-3


def test_bad_lengths_and_shapes_are_user_errors(small_params):
    params = small_params
    motions = _random_motions(SMALL, [12, 12], 12, seed=0)
    with pytest.raises(T2LMError, match="lengths"):
        embed_motions(SMALL, params, motions, np.array([12, 3]))  # 3 frames: no motion-encoder step
    with pytest.raises(T2LMError, match="lengths"):
        embed_motions(SMALL, params, motions, np.array([12, 13]))
    with pytest.raises(T2LMError, match="263"):
        embed_motions(SMALL, params, motions[..., :259], np.array([12, 12]))
    word_embs, pos_onehot = _random_texts(SMALL, [3, 3], seed=0)
    with pytest.raises(T2LMError, match="sentence lengths"):
        embed_texts(SMALL, params, word_embs, pos_onehot, np.array([0, 3]))
    with pytest.raises(T2LMError, match="dim_motion_hidden"):
        EvaluatorConfig(dim_motion_hidden=0)


def test_init_follows_the_reference_initialisation(small_params):
    assert set(small_params) == {"text_encoder", "motion_encoder", "movement_encoder"}
    shapes = jax.tree_util.tree_map(lambda leaf: leaf.shape, parameter_shapes(SMALL))
    assert jax.tree_util.tree_map(lambda leaf: leaf.shape, small_params) == shapes
    gru = small_params["motion_encoder"]["gru"]
    bound = 1.0 / np.sqrt(SMALL.dim_motion_hidden)
    assert float(jnp.abs(gru["hidden_kernel"]).max()) <= bound
    assert float(jnp.abs(gru["hidden_kernel"]).max()) > 0.9 * bound
    assert float(jnp.abs(small_params["movement_encoder"]["conv_0"]["bias"]).max()) == 0.0
    np.testing.assert_array_equal(small_params["text_encoder"]["output_net"]["layer_norm"]["scale"], 1.0)
    kernel = np.asarray(small_params["movement_encoder"]["conv_0"]["kernel"])  # Xavier normal, [k, in, out]
    expected_std = np.sqrt(2.0 / (4 * kernel.shape[1] + 4 * kernel.shape[2]))
    assert abs(kernel.std() / expected_std - 1.0) < 0.1
    other = init_evaluator(SMALL, jax.random.key(1))
    assert float(jnp.abs(other["text_encoder"]["gru"]["initial_hidden"]
                         - small_params["text_encoder"]["gru"]["initial_hidden"]).max()) > 0.1


def test_flax_safetensors_round_trip(tmp_path, small_params):
    params = small_params
    folder = convert.save_flax_evaluator(tmp_path / "evaluator", SMALL, params)
    config, loaded = convert.load_flax_evaluator(folder)
    assert config == SMALL
    assert jax.tree_util.tree_structure(loaded) == jax.tree_util.tree_structure(jax.device_get(params))
    for original, restored in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(loaded)):
        np.testing.assert_array_equal(np.asarray(original), restored)

    config_path = folder / convert.CONFIG_FILE
    config_path.write_text(json.dumps({**json.loads(config_path.read_text()), "dim_word": 11}))
    with pytest.raises(T2LMError, match="input_emb/kernel"):
        convert.load_flax_evaluator(folder)
    (folder / convert.CONFIG_FILE).unlink()
    with pytest.raises(T2LMError, match=convert.CONFIG_FILE):
        convert.load_flax_evaluator(folder)


def _official_states(torch_reference):
    modules = torch_reference.build_torch_evaluator(SMALL, seed=0)
    return {name: module.state_dict() for name, module in modules.items()}


def test_checkpoint_key_errors_name_the_key_and_file(torch_reference, tmp_path):
    import torch

    path = tmp_path / "finest.tar"
    states = _official_states(torch_reference)
    del states["text_encoder"]["gru.bias_hh_l0_reverse"]
    torch.save(states, path)
    with pytest.raises(T2LMError, match=r"text_encoder has no tensor 'gru.bias_hh_l0_reverse'") as error:
        convert.load_official_evaluator(path)
    assert str(path) in str(error.value)

    states = _official_states(torch_reference)
    states["movement_encoder"]["main.6.weight"] = torch.zeros(3)
    torch.save(states, path)
    with pytest.raises(T2LMError, match=r"unexpected tensor movement_encoder.main.6.weight"):
        convert.load_official_evaluator(path)

    states = _official_states(torch_reference)
    del states["motion_encoder"]
    torch.save(states, path)
    with pytest.raises(T2LMError, match="motion_encoder"):
        convert.load_official_evaluator(path)

    states = _official_states(torch_reference)  # motion encoder reading a different movement width
    states["motion_encoder"]["input_emb.weight"] = torch.zeros(SMALL.dim_motion_hidden, 5)
    torch.save(states, path)
    with pytest.raises(T2LMError, match="motion_encoder/input_emb/kernel"):
        convert.load_official_evaluator(path)


def test_checkpoint_file_errors(torch_reference, tmp_path):
    import torch

    missing = tmp_path / "absent.tar"
    with pytest.raises(T2LMError, match="absent.tar"):
        convert.load_official_evaluator(missing)
    garbage = tmp_path / "garbage.tar"
    garbage.write_bytes(b"not a checkpoint at all")
    with pytest.raises(T2LMError, match="garbage.tar"):
        convert.load_official_evaluator(garbage)
    pickled = tmp_path / "pickled.tar"
    modules = torch_reference.build_torch_evaluator(SMALL, seed=0)
    torch_reference.save_official_layout(modules, pickled, extra={"note": torch_reference.TrainingNote("x")})
    with pytest.raises(T2LMError, match="pickled.tar.*allow_pickle=True"):
        convert.load_official_evaluator(pickled)
    config, _ = convert.load_official_evaluator(pickled, allow_pickle=True)
    assert config == SMALL
    not_a_dict = tmp_path / "list.tar"
    torch.save([torch.zeros(2)], not_a_dict)
    with pytest.raises(T2LMError, match="list.tar"):
        convert.load_official_evaluator(not_a_dict)


def test_missing_torch_gives_install_hint(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now raises ImportError
    with pytest.raises(T2LMError, match="pip install torch"):
        convert.load_official_evaluator(tmp_path / "finest.tar")


# ---- word vectors ---------------------------------------------------------------------------------------------

VOCABULARY = ["unk", "sos", "eos", "a", "person", "walk", "left", "slowly", "the"]
DIM = SMALL.dim_word


def _write_vocabulary(folder):
    """Tiny official-layout files: rows stored in a shuffled order, so the index file matters. 'hidden' has a
    row and an index but is not in the word list (the reference treats it as unknown)."""
    rows = {word: row for row, word in zip([5, 0, 8, 2, 7, 1, 3, 6, 4], VOCABULARY)}
    rows["hidden"] = 9
    vectors = np.zeros((10, DIM), np.float32)
    for word, row in rows.items():
        vectors[row] = (VOCABULARY + ["hidden"]).index(word) * 10.0 + np.arange(DIM)
    np.save(folder / "our_vab_data.npy", vectors)
    with open(folder / "our_vab_words.pkl", "wb") as handle:
        pickle.dump(list(VOCABULARY), handle)
    with open(folder / "our_vab_idx.pkl", "wb") as handle:
        pickle.dump(rows, handle)


def _vector(word):
    """The vector written for `word` by `_write_vocabulary` (its position in VOCABULARY times 10, + 0..3)."""
    return VOCABULARY.index(word) * 10.0 + np.arange(DIM, dtype=np.float32)


def _onehot(category):
    onehot = np.zeros(15, np.float32)
    onehot[POS_CATEGORIES.index(category)] = 1.0
    return onehot


def test_pos_conventions():
    assert POS_CATEGORIES == ("VERB", "NOUN", "DET", "ADP", "NUM", "AUX", "PRON", "ADJ", "ADV", "Loc_VIP",
                              "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP", "OTHER")
    assert list(VIP_WORDS) == ["Loc_VIP", "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP"]
    assert pos_category("walk", "NOUN") == "Act_VIP"
    assert pos_category("knee", "NOUN") == "Body_VIP"
    assert pos_category("person", "PROPN") == "OTHER"


def test_caption_tokens_to_vectors_onehots_and_length(tmp_path):
    _write_vocabulary(tmp_path)
    vectorizer = WordVectorizer.from_folder(tmp_path)
    assert len(vectorizer) == len(VOCABULARY) and vectorizer.dim == DIM
    tokens = ["a/DET", "person/NOUN", "walk/VERB", "left/ADJ", "slowly/ADV", "zebra/NOUN", "the/PROPN",
              "hidden/NOUN"]
    word_embs, pos_onehot, sent_len = vectorizer.encode_caption(tokens)
    assert word_embs.shape == (22, DIM) and pos_onehot.shape == (22, 15) and sent_len == 10
    expected = [("sos", "OTHER"), ("a", "DET"), ("person", "NOUN"), ("walk", "Act_VIP"), ("left", "Loc_VIP"),
                ("slowly", "Desc_VIP"), ("unk", "OTHER"), ("the", "OTHER"), ("unk", "OTHER"), ("eos", "OTHER")]
    expected += [("unk", "OTHER")] * 12
    np.testing.assert_array_equal(word_embs, np.stack([_vector(word) for word, _ in expected]))
    np.testing.assert_array_equal(pos_onehot, np.stack([_onehot(category) for _, category in expected]))

    long_caption = ["person/NOUN"] * 19 + ["walk/VERB", "a/DET", "the/DET", "left/ADV"]  # 23 tokens
    word_embs, pos_onehot, sent_len = vectorizer.encode_caption(long_caption)
    assert sent_len == 22  # sos + the first 20 + eos
    np.testing.assert_array_equal(word_embs[20], _vector("walk"))
    np.testing.assert_array_equal(word_embs[21], _vector("eos"))
    assert [vectorizer.encode_caption(["a/DET"] * count)[2] for count in (0, 19, 20, 21)] == [2, 21, 22, 22]

    batch_embs, batch_onehot, batch_lens = vectorizer.encode_captions([tokens, long_caption, ["a/DET"]])
    assert batch_embs.shape == (3, 22, DIM) and batch_onehot.shape == (3, 22, 15)
    np.testing.assert_array_equal(batch_lens, [10, 22, 3])


def test_from_arrays_matches_folder_and_checks_input(tmp_path):
    vectors = np.stack([_vector(word) for word in VOCABULARY])
    vectorizer = WordVectorizer.from_arrays(VOCABULARY, vectors)
    _write_vocabulary(tmp_path)
    from_folder = WordVectorizer.from_folder(tmp_path)
    tokens = ["a/DET", "person/NOUN", "walk/VERB", "zebra/NOUN"]
    for left, right in zip(vectorizer.encode_caption(tokens), from_folder.encode_caption(tokens)):
        np.testing.assert_array_equal(left, right)
    with pytest.raises(T2LMError, match="'unk'"):
        WordVectorizer.from_arrays(["a", "b"], np.zeros((2, 3)))
    with pytest.raises(T2LMError, match="3 words"):
        WordVectorizer.from_arrays(["unk", "a", "b"], np.zeros((2, 3)))
    with pytest.raises(T2LMError, match="word/POS"):
        vectorizer.lookup("noslash")


def test_word_vector_file_errors_name_the_file(tmp_path):
    _write_vocabulary(tmp_path)
    (tmp_path / "our_vab_idx.pkl").unlink()
    with pytest.raises(T2LMError, match="our_vab_idx.pkl"):
        WordVectorizer.from_folder(tmp_path)
    (tmp_path / "our_vab_idx.pkl").write_bytes(b"\x00garbage")
    with pytest.raises(T2LMError, match="our_vab_idx.pkl"):
        WordVectorizer.from_folder(tmp_path)
    _write_vocabulary(tmp_path)
    (tmp_path / "our_vab_data.npy").write_bytes(b"not numpy")
    with pytest.raises(T2LMError, match="our_vab_data.npy"):
        WordVectorizer.from_folder(tmp_path)


def test_vectorized_captions_feed_the_text_encoder(tmp_path, small_params):
    _write_vocabulary(tmp_path)
    vectorizer = WordVectorizer.from_folder(tmp_path)
    word_embs, pos_onehot, sent_lens = vectorizer.encode_captions([["a/DET", "person/NOUN"], ["walk/VERB"] * 30])
    embeddings = embed_texts(SMALL, small_params, word_embs, pos_onehot, sent_lens)
    assert embeddings.shape == (2, SMALL.dim_coemb_hidden) and bool(jnp.all(jnp.isfinite(embeddings)))
