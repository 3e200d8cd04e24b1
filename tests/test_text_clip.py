"""The Flax CLIP text tower against transformers' PyTorch CLIP on small randomly initialised checkpoints.

Each fixture writes a local Hugging Face folder: a seeded random ``CLIPModel`` / ``CLIPTextModelWithProjection``
/ ``CLIPTextModel`` (parameters perturbed so LayerNorms and biases are not trivial) saved with
``save_pretrained``, and a tiny CLIP byte-level BPE tokenizer (``vocab.json`` + ``merges.txt`` written here,
``</w>`` end-of-word markers, ``<|startoftext|>`` / ``<|endoftext|>`` last, as in CLIP) saved beside it.
The PyTorch references skip only when torch is not installed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.text.cache import TextBackbone
from t2lm_jax.text.clip import (
    CLIP_TEXT_NAME,
    CLIPTextConfig,
    CLIPTextEncoder,
    clip_text_apply,
    load_clip_text_params,
)

torch = pytest.importorskip("torch")
transformers = pytest.importorskip("transformers")

WORDS = ["a", "person", "walks", "forward", "the", "and", "turns", "around", "jumps", "sits", "down", "on",
         "chair", "then", "waves", "hand", "left", "right", "slowly", "man", "'s", "it"]
SENTENCES = [
    "walk",
    "A person walks forward, turns around and sits down on a chair.",
    "a man jumps!!! then... waves?? (twice) -- and stops; ok: 'done'.",
    "  leading   and trailing spaces  ",
    "The PERSON Is Dancing Salsa With Their Arms Raised",
    "café naïve résumé — über 3.5 m/s",
    "",
    "it's the left hand",
    "a figure " + "slowly walks in a circle while waving both hands above the head, " * 8,  # > 77 tokens
    "stand.",
]
HIDDEN, PROJECTION = 64, 32


def _bytes_to_unicode() -> dict[int, str]:
    """CLIP / GPT-2's reversible byte → printable character table."""
    printable = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + list(
        range(ord("®"), ord("ÿ") + 1)
    )
    chars = printable[:]
    extra = 0
    for byte in range(256):
        if byte not in printable:
            printable.append(byte)
            chars.append(256 + extra)
            extra += 1
    return dict(zip(printable, map(chr, chars)))


def _vocab_and_merges() -> tuple[dict[str, int], list[tuple[str, str]]]:
    """CLIP's layout: 256 byte symbols, the same with ``</w>``, merges in rank order, then the two specials."""
    byte_chars = list(_bytes_to_unicode().values())
    tokens = byte_chars + [char + "</w>" for char in byte_chars]
    merges: list[tuple[str, str]] = []
    for word in WORDS:
        symbols = list(word[:-1]) + [word[-1] + "</w>"]
        merged = symbols[0]
        for symbol in symbols[1:]:
            merge = (merged, symbol)
            merged += symbol
            if merge not in merges:
                merges.append(merge)
                tokens.append(merged)
    tokens += ["<|startoftext|>", "<|endoftext|>"]
    return {token: index for index, token in enumerate(tokens)}, merges


def _make_tokenizer():
    vocab, merges = _vocab_and_merges()
    return transformers.CLIPTokenizer(vocab=vocab, merges=merges), vocab


def _perturb(model) -> None:
    generator = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.add_(0.05 * torch.randn(parameter.shape, generator=generator))


def _text_config(vocab: dict[str, int], legacy_eos: bool) -> dict:
    return dict(
        vocab_size=len(vocab), hidden_size=HIDDEN, intermediate_size=128, num_hidden_layers=2,
        num_attention_heads=4, max_position_embeddings=77, hidden_act="quick_gelu",
        bos_token_id=vocab["<|startoftext|>"], pad_token_id=vocab["<|endoftext|>"],
        eos_token_id=2 if legacy_eos else vocab["<|endoftext|>"],
    )


def _save(model, tokenizer, folder) -> None:
    model.save_pretrained(folder)
    tokenizer.save_pretrained(folder)


@pytest.fixture(scope="module")
def tokenizer_and_vocab():
    return _make_tokenizer()


@pytest.fixture(scope="module")
def clip_folder(tmp_path_factory, tokenizer_and_vocab):
    """Full ``CLIPModel`` (text + small vision tower), current ``eos_token_id`` rule."""
    tokenizer, vocab = tokenizer_and_vocab
    torch.manual_seed(0)
    config = transformers.CLIPConfig(
        text_config=_text_config(vocab, legacy_eos=False),
        vision_config=dict(hidden_size=32, intermediate_size=64, num_hidden_layers=1, num_attention_heads=4,
                           image_size=32, patch_size=16),
        projection_dim=PROJECTION,
    )
    model = transformers.CLIPModel(config)
    _perturb(model)
    folder = tmp_path_factory.mktemp("clip-model")
    _save(model, tokenizer, folder)
    return folder


@pytest.fixture(scope="module")
def projection_folder(tmp_path_factory, tokenizer_and_vocab):
    """Flat ``CLIPTextModelWithProjection`` with the legacy ``eos_token_id == 2`` (highest-id pooling)."""
    tokenizer, vocab = tokenizer_and_vocab
    torch.manual_seed(2)
    config = transformers.CLIPTextConfig(**_text_config(vocab, legacy_eos=True), projection_dim=PROJECTION)
    model = transformers.CLIPTextModelWithProjection(config)
    _perturb(model)
    folder = tmp_path_factory.mktemp("clip-text-projection")
    _save(model, tokenizer, folder)
    return folder


@pytest.fixture(scope="module")
def bare_folder(tmp_path_factory, tokenizer_and_vocab):
    """Flat ``CLIPTextModel``: no ``text_projection``, embeddings are the pooled hidden states."""
    tokenizer, vocab = tokenizer_and_vocab
    torch.manual_seed(3)
    model = transformers.CLIPTextModel(transformers.CLIPTextConfig(**_text_config(vocab, legacy_eos=False)))
    _perturb(model)
    folder = tmp_path_factory.mktemp("clip-text")
    _save(model, tokenizer, folder)
    return folder


def _torch_reference(folder, kind: str, texts):
    """``(last hidden states, mask, text embeddings)`` from transformers (eager attention), one padded batch."""
    tokenizer = transformers.AutoTokenizer.from_pretrained(str(folder), local_files_only=True)
    cls = {"clip": transformers.CLIPModel, "projection": transformers.CLIPTextModelWithProjection,
           "bare": transformers.CLIPTextModel}[kind]
    model = cls.from_pretrained(str(folder), local_files_only=True, attn_implementation="eager").eval()
    batch = tokenizer(list(texts), padding=True, truncation=True, max_length=77, return_tensors="pt")
    with torch.no_grad():
        if kind == "clip":
            out = model.get_text_features(**batch)
            embeds = out.pooler_output if hasattr(out, "pooler_output") else out
            hidden = model.text_model(**batch).last_hidden_state
        elif kind == "projection":
            out = model(**batch)
            embeds, hidden = out.text_embeds, out.last_hidden_state
        else:
            out = model(**batch)
            embeds, hidden = out.pooler_output, out.last_hidden_state
    return hidden.numpy(), batch["attention_mask"].numpy(), embeds.numpy()


@pytest.mark.parametrize("kind", ["clip", "projection", "bare"])
def test_matches_pytorch(kind, request):
    folder = request.getfixturevalue({"clip": "clip_folder", "projection": "projection_folder",
                                      "bare": "bare_folder"}[kind])
    ref_hidden, ref_mask, ref_embeds = _torch_reference(folder, kind, SENTENCES)

    raw = CLIPTextEncoder(folder, normalize=False)
    assert raw.dim == (HIDDEN if kind == "bare" else PROJECTION)
    assert raw.config.with_projection == (kind != "bare")
    # "clip": several batches (sorted by length, power-of-two rows); the others: one batch (fewer compiles).
    batch_size = 4 if kind == "clip" else 16
    embeds = raw.embed(SENTENCES, batch_size=batch_size)
    assert embeds.shape == (len(SENTENCES), raw.dim) and embeds.dtype == np.float32
    embed_diff = np.abs(embeds - ref_embeds).max()
    assert embed_diff < 1e-4, embed_diff

    if kind != "bare":
        normalized = CLIPTextEncoder(folder).embed(SENTENCES, batch_size=16)
        ref_normalized = ref_embeds / np.linalg.norm(ref_embeds, axis=-1, keepdims=True)
        np.testing.assert_allclose(np.linalg.norm(normalized, axis=-1), 1.0, atol=1e-5)
        assert np.abs(normalized - ref_normalized).max() < 1e-4

    tokens = raw.encode_tokens(SENTENCES, batch_size=batch_size)
    width = min(tokens.hidden_states.shape[1], ref_hidden.shape[1])
    assert tokens.hidden_states.shape[1] % raw.length_bucket == 0 or tokens.hidden_states.shape[1] == 77
    np.testing.assert_array_equal(tokens.attention_mask[:, :width], ref_mask[:, :width])
    assert tokens.attention_mask[:, width:].sum() == 0 and ref_mask[:, width:].sum() == 0
    valid = ref_mask[:, :width, None].astype(bool)
    hidden_diff = np.abs(np.where(valid, tokens.hidden_states[:, :width] - ref_hidden[:, :width], 0.0)).max()
    assert hidden_diff < 1e-4, hidden_diff
    assert np.all(tokens.hidden_states[~tokens.attention_mask.astype(bool)] == 0.0)
    print(f"{kind}: max |embed diff| {embed_diff:.2e}, max |hidden diff| {hidden_diff:.2e}")


def test_pure_module_matches_pytorch_on_one_padded_batch(clip_folder):
    """The linen module on the exact transformers batch (its padding), not via the encoder's buckets."""
    tokenizer = transformers.AutoTokenizer.from_pretrained(str(clip_folder), local_files_only=True)
    batch = tokenizer(SENTENCES, padding=True, truncation=True, max_length=77, return_tensors="np")
    config = CLIPTextConfig.from_folder(clip_folder)
    params = load_clip_text_params(clip_folder)
    out = clip_text_apply(config, params, batch["input_ids"], batch["attention_mask"])
    ref_hidden, ref_mask, ref_embeds = _torch_reference(clip_folder, "clip", SENTENCES)
    assert np.abs(np.asarray(out.text_embeds) - ref_embeds).max() < 1e-4
    valid = ref_mask[..., None].astype(bool)
    assert np.abs(np.where(valid, np.asarray(out.last_hidden_state) - ref_hidden, 0)).max() < 1e-4


def test_tokenization_matches_transformers(clip_folder, tokenizer_and_vocab):
    tokenizer, vocab = tokenizer_and_vocab
    encoder = CLIPTextEncoder(clip_folder)
    batch = encoder.tokenize(SENTENCES)
    reference = tokenizer(SENTENCES, padding=True, truncation=True, max_length=77, return_tensors="np")
    length = reference["input_ids"].shape[1]
    assert length == 77  # the long sentence is truncated
    assert batch.input_ids.shape == (len(SENTENCES), 77)
    np.testing.assert_array_equal(batch.input_ids, reference["input_ids"])
    np.testing.assert_array_equal(batch.attention_mask, reference["attention_mask"])
    bos, eos = vocab["<|startoftext|>"], vocab["<|endoftext|>"]
    assert bos == len(vocab) - 2 and eos == len(vocab) - 1
    short = encoder.tokenize(["The person walks", ""])
    assert short.input_ids.shape == (2, encoder.length_bucket)
    assert short.input_ids[0, :5].tolist() == [bos, vocab["the</w>"], vocab["person</w>"], vocab["walks</w>"], eos]
    assert short.input_ids[1, :2].tolist() == [bos, eos] and short.attention_mask[1].sum() == 2
    assert np.all(short.input_ids[0, 5:] == encoder.pad_token_id)


def test_backbone_attributes(clip_folder):
    encoder = CLIPTextEncoder(clip_folder)
    assert isinstance(encoder, TextBackbone)
    assert encoder.name == f"{CLIP_TEXT_NAME}:{clip_folder.name}"
    assert encoder.weights_hash == hashlib.sha256((clip_folder / "model.safetensors").read_bytes()).hexdigest()
    assert encoder.embed([]).shape == (0, PROJECTION)
    before = encoder.model_calls
    single = encoder.embed(["a person walks"])
    assert encoder.model_calls == before + 1
    np.testing.assert_allclose(single[0], encoder.embed(["x", "a person walks"])[1], atol=1e-6)
    with pytest.raises(T2LMError, match="list of strings"):
        encoder.embed("a person walks")


def test_config_layouts(clip_folder, projection_folder, bare_folder):
    full = CLIPTextConfig.from_folder(clip_folder)
    assert (full.hidden_size, full.projection_dim, full.with_projection, full.output_dim) == (
        HIDDEN, PROJECTION, True, PROJECTION)
    flat = CLIPTextConfig.from_folder(projection_folder)
    assert flat.eos_token_id == 2 and flat.with_projection and flat.projection_dim == PROJECTION
    bare = CLIPTextConfig.from_folder(bare_folder)
    assert not bare.with_projection and bare.output_dim == HIDDEN
    defaults = CLIPTextConfig.from_dict({"model_type": "clip", "text_config": {}, "projection_dim": 512})
    assert (defaults.vocab_size, defaults.hidden_size, defaults.num_hidden_layers, defaults.hidden_act) == (
        49408, 512, 12, "quick_gelu")
    with pytest.raises(T2LMError, match="model_type"):
        CLIPTextConfig.from_dict({"model_type": "bert"}, source="somewhere/config.json")
    with pytest.raises(T2LMError, match="hidden_act"):
        CLIPTextConfig.from_dict({"model_type": "clip_text_model", "hidden_act": "swish-ish"})


def _copy(folder, tmp_path, name="copy"):
    target = tmp_path / name
    shutil.copytree(folder, target)
    return target


@pytest.mark.parametrize("missing", ["model.safetensors", "config.json"])
def test_missing_file_is_named(clip_folder, tmp_path, missing):
    folder = _copy(clip_folder, tmp_path)
    (folder / missing).unlink()
    with pytest.raises(T2LMError, match=str(folder / missing).replace("\\", "\\\\")):
        CLIPTextEncoder(folder)


def test_missing_tokenizer_and_folder_are_named(clip_folder, tmp_path):
    folder = _copy(clip_folder, tmp_path)
    for name in ("tokenizer.json", "vocab.json", "merges.txt"):
        (folder / name).unlink(missing_ok=True)
    with pytest.raises(T2LMError, match="tokenizer"):
        CLIPTextEncoder(folder)
    with pytest.raises(T2LMError, match="nowhere"):
        CLIPTextEncoder(tmp_path / "nowhere")
    with pytest.raises(T2LMError, match="model.safetensors"):
        load_clip_text_params(tmp_path / "nowhere")


def test_wrong_shape_and_missing_tensor_name_the_file(clip_folder, tmp_path):
    from safetensors.numpy import load_file, save_file

    folder = _copy(clip_folder, tmp_path)
    weights = folder / "model.safetensors"
    tensors = load_file(str(weights))
    name = "text_model.encoder.layers.1.mlp.fc1.weight"
    tensors[name] = tensors[name][:-1]
    save_file(tensors, str(weights))
    with pytest.raises(T2LMError, match="fc1.weight") as error:
        CLIPTextEncoder(folder)
    assert str(weights) in str(error.value)

    tensors = load_file(str(clip_folder / "model.safetensors"))
    del tensors["text_model.final_layer_norm.bias"]
    tensors["text_model.encoder.layers.9.mlp.fc1.weight"] = np.zeros((1, 1), np.float32)
    save_file(tensors, str(weights))
    with pytest.raises(T2LMError, match="final_layer_norm") as error:
        load_clip_text_params(folder)
    assert str(weights) in str(error.value) and "layers.9" in str(error.value)

    weights.write_bytes(b"not a safetensors file")
    with pytest.raises(T2LMError, match="cannot be read"):
        CLIPTextEncoder(folder)


def test_projection_config_must_fit_weights(clip_folder):
    config = dataclasses.replace(CLIPTextConfig.from_folder(clip_folder), projection_dim=PROJECTION + 1)
    with pytest.raises(T2LMError, match="text_projection"):
        load_clip_text_params(clip_folder, config)
    data = json.loads((clip_folder / "config.json").read_text())
    assert data["text_config"]["projection_dim"] != PROJECTION  # CLIPModel keeps its width at the top level


def test_eos_position_rules():
    """transformers' two rules: legacy ``eos_token_id == 2`` → highest id; else first ``eos_token_id``."""
    from t2lm_jax.text.clip import eos_positions

    ids = np.array([[3, 9, 5, 5, 1]], np.int32)
    ones = np.ones_like(ids)
    legacy = CLIPTextConfig(vocab_size=10, eos_token_id=2)
    current = CLIPTextConfig(vocab_size=10, eos_token_id=5)
    assert int(eos_positions(legacy, ids, ones)[0]) == 1
    assert int(eos_positions(current, ids, ones)[0]) == 2
    masked = np.array([[1, 0, 1, 1, 1]], np.int32)  # masked positions never win
    assert int(eos_positions(legacy, ids, masked)[0]) == 2
    assert int(eos_positions(current, np.array([[3, 9, 1, 5, 5]]), np.array([[1, 1, 1, 0, 1]]))[0]) == 4
