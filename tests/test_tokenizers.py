"""The text backbones tokenize with `tokenizers` (tokenizer.json) and give transformers' ids; a normal run imports
neither transformers nor torch and prints nothing on stderr."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.text.encoding import load_tokenizer, special_token_id, token_ids
from t2lm_jax.text.minilm import MiniLMEncoder

transformers = pytest.importorskip("transformers")
from test_text_clip import _make_tokenizer  # noqa: E402  (the tiny CLIP BPE of the CLIP tests)

WORDS = ["a", "person", "walks", "forward", "The", "MAN", "turns", "around", "jumps", "sits", "down", "on", "chair",
         "then", "waves", "his", "left", "right", "hand", "slowly", "counterclockwise", "360°", "3.5", "m/s", "it's",
         "don't", "café", "naïve", "über", "—", "...", "!!", "?", "(twice)", "'done'", "salto", "cartwheel", "蹲下",
         "走路", "🙂", "x-axis", "two-step", "e.g.", "\t", "  ", "re-enter", "Ångström", "ﬁne", "½", "z̃"]


def random_sentences(count: int, seed: int) -> list[str]:
    """`count` seeded sentences: 0 to 40 words drawn from WORDS (case, punctuation, accents, CJK, emoji, odd
    whitespace), joined by one or two spaces, some with leading or trailing blanks; three of them longer than any
    tokenizer's limit."""
    rng = np.random.default_rng(seed)
    sentences = []
    for index in range(count):
        size = int(rng.integers(0, 41)) if index % 100 else 400  # every 100th: truncated
        words = [WORDS[i] for i in rng.integers(0, len(WORDS), size=size)]
        text = "".join(word + (" " if rng.random() < 0.8 else "  ") for word in words)
        sentences.append((" " if rng.random() < 0.2 else "") + text.rstrip() + ("." if rng.random() < 0.5 else ""))
    return sentences


SENTENCES = random_sentences(300, seed=0)


def test_minilm_ids_equal_transformers_on_300_sentences():
    encoder = MiniLMEncoder()
    reference = transformers.AutoTokenizer.from_pretrained(str(encoder.model_dir), local_files_only=True)
    prepared = [text.strip().lower() if encoder.lower_case else text.strip() for text in SENTENCES]
    want = reference(prepared, truncation=True, max_length=encoder.max_length, padding=False)["input_ids"]
    got = encoder._token_lists(SENTENCES)
    assert got == [list(ids) for ids in want]
    assert max(map(len, got)) == encoder.max_length  # the long ones were truncated, [SEP] kept last
    assert all(ids[-1] == reference.sep_token_id for ids in got)
    # Word pieces without special tokens (the evaluator's static vectors use them).
    pieces = token_ids(encoder.tokenizer, WORDS, add_special_tokens=False)
    assert pieces == [reference(word, add_special_tokens=False)["input_ids"] for word in WORDS]
    assert encoder.tokenizer.token_to_id(encoder.tokenizer.model.unk_token) == reference.unk_token_id


def test_clip_ids_and_pad_equal_transformers(tmp_path):
    tokenizer, _ = _make_tokenizer()
    tokenizer.save_pretrained(tmp_path)
    reference = transformers.AutoTokenizer.from_pretrained(str(tmp_path), local_files_only=True)
    ours = load_tokenizer(tmp_path, 77, "CLIP")
    want = reference(SENTENCES, truncation=True, max_length=77, padding=False)["input_ids"]
    assert token_ids(ours, SENTENCES) == [list(ids) for ids in want]
    assert max(len(ids) for ids in want) == 77
    assert special_token_id(tmp_path, ours, "pad_token") == reference.pad_token_id
    assert special_token_id(tmp_path, ours, "no_such_token") is None


def test_a_folder_without_tokenizer_json_is_named(tmp_path):
    with pytest.raises(T2LMError, match=r"tokenizer\.json: missing; the CLIP tokenizer"):
        load_tokenizer(tmp_path, 77, "CLIP")
    (tmp_path / "tokenizer.json").write_text("{not json")
    with pytest.raises(T2LMError, match=r"tokenizer\.json: cannot read the CLIP tokenizer"):
        load_tokenizer(tmp_path, 77, "CLIP")


def test_generate_imports_neither_transformers_nor_torch_and_prints_nothing_on_stderr(tmp_path):
    script = (
        "import sys\n"
        "from t2lm_jax import cli\n"
        f"code = cli.main(['t2lm', 'generate', '--text=a person walks forward.', '--length=40', '--out={tmp_path / 'g'}'])\n"
        "print(code, 'transformers' in sys.modules, 'torch' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert done.stdout.splitlines()[-1] == "0 False False", done.stdout
    assert done.stderr == ""
    assert (tmp_path / "g" / "joints.npy").is_file()
