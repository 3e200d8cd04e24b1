"""Fuzzing the prompts file of `t2lm generate --prompts=FILE` (`t2lm_jax.generate.parse_prompts_file`), both
forms: `text#frames` lines and .json lists.

Files are built from structured pieces (sentence lines with padding, tabs, CRLF, a byte-order mark, unicode,
comments, blank lines, extra '#', empty texts, huge / negative / float / non-ASCII frames; JSON lists with wrong
types, missing or extra keys, nesting) together with what the grammar (`generate.PROMPTS_GRAMMAR`) says they
hold, written here independently of the parser: the parser must return exactly those sentences, or refuse the
file with one line naming the file and the first bad line (or JSON sentence). A smaller number of files go
through the whole command (`run_command_checked`): exit 0 with the parsed sentences in segments.json, or exit 2
with one line naming the file, nothing written.
"""

from __future__ import annotations

import json
import re

import pytest
from fuzzing import check_one_line, fresh_example_folder, fuzz_settings, run_command_checked
from hypothesis import assume, event, given
from hypothesis import strategies as st

from t2lm_jax.errors import T2LMError
from t2lm_jax.generate import Prompt, parse_prompts_file

# Characters a text may hold: letters, digits, punctuation, unicode (accents, CJK, emoji, RTL), and
# separators other than \n and \r that str.splitlines() would wrongly break a line at.
TEXT_ALPHABET = st.sampled_from(list("abcdefghijklmnopqrstuvwxyz ABCXYZ0123456789.,;:'\"!?()-_/\\") +
                                ["é", "ß", "ñ", "人", "走", "🙂", "ا", "\u00a0", "\u2028", "\u2029", "\x85", "\x0b",
                                 "\x0c", "\x1c", "\u200b", "\t"])
PADDING = st.sampled_from(["", " ", "\t", "  ", " \t ", "\u3000"])
NUMBER = re.compile(r"[+-]?[0-9]+(\.[0-9]*)?([eE][+-]?[0-9]+)?")


def _is_number(text: str) -> bool:
    return NUMBER.fullmatch(text.strip()) is not None


@st.composite
def sentence_texts(draw) -> str:
    """A text with something that is not white space, without '#' or a line break."""
    text = draw(st.text(TEXT_ALPHABET, min_size=1, max_size=30))
    assume(text.strip())
    return text


GOOD_FRAMES = st.integers(1, 999_999_999).map(str)
BAD_FRAMES = st.one_of(
    st.sampled_from(["", "0", "00", "-5", "+80", "80.0", "1e3", "6.5", "eighty", "8_0", "0x40", "٨٠", "８０", "8 0",
                     "80frames", "∞", "nan", "9" * 30, "-" + "9" * 25]),
    st.integers(-10**6, 0).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr))


@st.composite
def line_items(draw):
    """(line, expected): expected is a Prompt, None (a line the parser skips) or "bad" (it must refuse it)."""
    kind = draw(st.sampled_from(["sentence"] * 6 + ["blank", "comment", "extra_hash", "empty_text", "bad_frames",
                                                    "no_hash"]))
    left, middle, right, around = draw(PADDING), draw(PADDING), draw(PADDING), draw(PADDING)
    if kind == "blank":
        return draw(st.sampled_from(["", " ", "\t", "   \t"])), None
    if kind == "comment":
        body = draw(st.text(TEXT_ALPHABET | st.just("#"), max_size=30))
        line = f"{left}#{body}"
        if line.strip().count("#") == 1 and _is_number(body):
            return line, "bad"  # '#60' alone: a sentence without a text
        return line, None
    if kind == "no_hash":
        return f"{left}{draw(sentence_texts())}{right}", "bad"
    if kind == "empty_text":
        return f"{left}{draw(st.sampled_from(['', ' ', chr(9)]))}#{middle}{draw(GOOD_FRAMES)}{right}", "bad"
    text = draw(sentence_texts())
    if kind == "extra_hash":
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + "#" + text[cut:]
    frames = draw(BAD_FRAMES) if kind == "bad_frames" else draw(GOOD_FRAMES)
    line = f"{left}{text}{around}#{middle}{frames}{right}"
    if line.strip().startswith("#"):  # the text began with '#' after all: a comment unless '#NUMBER' alone
        return line, ("bad" if line.strip().count("#") == 1 and _is_number(frames) else None)
    if kind == "extra_hash" or kind == "bad_frames":
        return line, "bad"
    return line, Prompt(text.strip(), int(frames))


@st.composite
def text_files(draw) -> tuple[bytes, list, int | None]:
    """(file bytes, expected prompts, line number of the first bad line or None)."""
    items = draw(st.lists(line_items(), max_size=8))
    newline = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    bom = draw(st.booleans())
    trailing = draw(st.booleans())
    content = newline.join(line for line, _ in items) + (newline if trailing and items else "")
    data = (b"\xef\xbb\xbf" if bom else b"") + content.encode("utf-8")
    first_bad = next((number for number, (_, expected) in enumerate(items, start=1) if expected == "bad"), None)
    prompts = [expected for _, expected in items if isinstance(expected, Prompt)]
    return data, prompts, first_bad


def _check_error(error: T2LMError, path, line: int | None = None, sentence: int | None = None) -> None:
    message = str(error)
    check_one_line(message, [path])
    if line is not None:
        assert f"{path}:{line}:" in message, (line, message)
    if sentence is not None:
        assert f"{path}: sentence {sentence}" in message, (sentence, message)


@fuzz_settings(300)
@given(case=text_files())
def test_prompt_lines_follow_the_grammar(tmp_path, case):
    data, prompts, first_bad = case
    path = tmp_path / "stream.txt"
    path.write_bytes(data)
    if first_bad is None and prompts:
        assert parse_prompts_file(path) == prompts
        return
    with pytest.raises(T2LMError) as caught:
        parse_prompts_file(path)
    _check_error(caught.value, path, line=first_bad)
    if first_bad is None:
        assert "has no sentences" in str(caught.value)


GOOD_ITEM = st.fixed_dictionaries({"text": sentence_texts(), "frames": st.integers(1, 10**8)})
BAD_VALUES = st.one_of(st.none(), st.booleans(), st.floats(allow_nan=True), st.text(max_size=5),
                       st.lists(st.integers(), max_size=2), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
                       st.integers(-10**30, 0), st.integers(10**9, 10**40))


@st.composite
def json_items(draw):
    """(item, good): an item of the JSON list and whether the grammar accepts it."""
    item = dict(draw(GOOD_ITEM))
    mutation = draw(st.sampled_from(["none"] * 5 + ["text", "frames", "missing", "extra", "not_object",
                                                    "empty_text", "surrogate"]))
    if mutation == "none":
        return item, True
    if mutation == "text":
        item["text"] = draw(BAD_VALUES.filter(lambda v: not isinstance(v, str)))
    elif mutation == "frames":
        item["frames"] = draw(BAD_VALUES)
    elif mutation == "missing":
        del item[draw(st.sampled_from(["text", "frames"]))]
    elif mutation == "extra":
        item[draw(st.sampled_from(["seconds", "Text", "", "length"]))] = 3
    elif mutation == "not_object":
        return draw(st.one_of(st.just([item]), st.just(list(item.values())), st.just(item["text"]), BAD_VALUES)), False
    elif mutation == "empty_text":
        item["text"] = draw(st.sampled_from(["", " ", "\t\n"]))
    else:
        item["text"] = "a person \ud800 walks"
    return item, False


@st.composite
def json_files(draw) -> tuple[bytes, list, int | None, bool]:
    """(file bytes, expected prompts, first bad sentence number, whole file bad)."""
    shape = draw(st.sampled_from(["list"] * 6 + ["object", "nested", "scalar", "garbage", "bom"]))
    items = draw(st.lists(json_items(), max_size=6))
    values = [item for item, _ in items]
    ensure_ascii = draw(st.booleans())
    first_bad = next((number for number, (_, good) in enumerate(items, start=1) if not good), None)
    prompts = [Prompt(item["text"].strip(), item["frames"]) for item, good in items if good]
    if shape == "object":
        return json.dumps({"prompts": values}).encode(), [], None, True
    if shape == "nested":
        return json.dumps([values]).encode(), [], 1, False  # its sentence 1 is a list
    if shape == "scalar":
        return json.dumps(draw(st.one_of(st.integers(), st.text(max_size=4), st.none()))).encode(), [], None, True
    text = json.dumps(values, ensure_ascii=ensure_ascii)
    if shape == "garbage":
        cut = draw(st.integers(0, len(text)))
        return (text[:cut] + draw(st.sampled_from(["}", ",", "]]", "x", "\x00"])) + text[cut:]).encode(
            "utf-8", "surrogatepass"), None, None, True
    data = text.encode("utf-8", "surrogatepass")
    raw_surrogate = not ensure_ascii and any(isinstance(v, dict) and "\ud800" in str(v.get("text")) for v in values)
    # written unescaped, half a surrogate pair is not UTF-8: the whole file is refused as such
    return (b"\xef\xbb\xbf" + data if shape == "bom" else data), prompts, first_bad, raw_surrogate


@fuzz_settings(300)
@given(case=json_files())
def test_prompt_json_lists_follow_the_grammar(tmp_path, case):
    data, prompts, first_bad, whole_file_bad = case
    path = tmp_path / "stream.json"
    path.write_bytes(data)
    if prompts is None:  # garbage inserted: either still a valid list of good items, or refused naming the file
        try:
            parsed = parse_prompts_file(path)
        except T2LMError as error:
            _check_error(error, path)
            return
        assert parsed and all(isinstance(p.text, str) and p.text.strip() and type(p.frames) is int and p.frames >= 1
                              for p in parsed)
        return
    if not whole_file_bad and first_bad is None and prompts:
        assert parse_prompts_file(path) == prompts
        return
    with pytest.raises(T2LMError) as caught:
        parse_prompts_file(path)
    _check_error(caught.value, path, sentence=None if whole_file_bad else first_bad)


@pytest.mark.parametrize("content,message", [
    ("#60\n", "stream.txt:1: empty text before '#60'"),
    ("a person walks#80\n  # 60\n", "stream.txt:2: empty text before '#60'"),
    ("a person walks#forward#80\n", "stream.txt:1: a sentence line has one '#', before its frames; this one has 2"),
    ("a person walks#80.0\n", "stream.txt:1: frames must be a positive whole number of frames (20 fps), got '80.0'"),
    ("a person walks#-5\n", "stream.txt:1: frames must be a positive whole number"),
    ("a person walks#٨٠\n", "stream.txt:1: frames must be an integer, got '٨٠'"),
    ("a person walks#8_0\n", "stream.txt:1: frames must be an integer, got '8_0'"),
    ("a person walks#" + "9" * 40 + "\n", "stream.txt:1: frames 999999999999... (40 digits) is far beyond"),
    ("# only comments\n\n", "has no sentences"),
    ("a person walks\n", "stream.txt:1: expected 'text#frames'"),
])
def test_prompt_lines_examples(tmp_path, content, message):
    path = tmp_path / "stream.txt"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(T2LMError) as caught:
        parse_prompts_file(path)
    assert message in str(caught.value) and str(path) in str(caught.value), str(caught.value)


def test_prompt_lines_strip_a_bom_and_keep_comments_out(tmp_path):
    path = tmp_path / "stream.txt"
    path.write_bytes("\ufeffa person waves#80\r\n# a comment#with#hashes\r\n\t walk\u2028on#\t40 \r\n".encode())
    assert parse_prompts_file(path) == [Prompt("a person waves", 80), Prompt("walk\u2028on", 40)]


@pytest.mark.parametrize("value,message", [
    ({"prompts": []}, "must hold a JSON list"),
    ([{"text": "run", "seconds": 3}], "sentence 1 must have exactly the keys 'text' and 'frames' (missing 'frames'; "
                                      "unknown 'seconds')"),
    ([{"text": "run", "frames": 60}, {"text": "", "frames": 60}], "sentence 2: 'text' is empty"),
    ([{"text": "run", "frames": 60.0}], "sentence 1: 'frames' must be an integer, got 60.0"),
    ([{"text": "run", "frames": True}], "sentence 1: 'frames' must be an integer, got true"),
    ([{"text": "run", "frames": "60"}], "sentence 1: 'frames' must be an integer, got a JSON string"),
    ([{"text": "run", "frames": -60}], "sentence 1: 'frames' must be a positive whole number of frames (20 fps), got -60"),
    ([{"text": 5, "frames": 60}], "sentence 1: 'text' must be a string, got a JSON integer"),
    ([[{"text": "run", "frames": 60}]], "sentence 1 must be an object"),
    ([], "has no sentences"),
])
def test_prompt_json_examples(tmp_path, value, message):
    path = tmp_path / "stream.json"
    path.write_text(json.dumps(value), encoding="utf-8")
    with pytest.raises(T2LMError) as caught:
        parse_prompts_file(path)
    assert message in str(caught.value) and str(path) in str(caught.value), str(caught.value)


def test_prompt_json_edge_files(tmp_path):
    path = tmp_path / "stream.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps([{"text": " run ", "frames": 60}]).encode())
    assert parse_prompts_file(path) == [Prompt("run", 60)]
    for data, message in ((b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
                          (b'[{"text": "run", "frames": ' + b"9" * 5000 + b"}]", "is not a prompts file"),
                          (b'[{"text": "a \\ud800 b", "frames": 60}]', "sentence 1: 'text' is not valid Unicode")):
        path.write_bytes(data)
        with pytest.raises(T2LMError) as caught:
            parse_prompts_file(path)
        assert message in str(caught.value) and str(path) in str(caught.value), str(caught.value)


@fuzz_settings(150)
@given(data=st.binary(max_size=400))
def test_prompt_parser_on_random_bytes(tmp_path, data):
    """Any bytes at all: sentences, or one line naming the file."""
    for suffix in (".txt", ".json"):
        path = tmp_path / f"prompts{suffix}"
        path.write_bytes(data)
        try:
            prompts = parse_prompts_file(path)
        except T2LMError as error:
            _check_error(error, path)
            continue
        assert prompts and all(isinstance(p.text, str) and p.text.strip() and type(p.frames) is int and p.frames >= 1
                               for p in prompts)


# ------------------------------------------------------------------------------------------------------------
# the whole command: few examples (each samples a motion), short lengths, one or two sentences


@st.composite
def command_files(draw) -> tuple[str, bytes]:
    """(suffix, bytes): mostly valid short streams (lengths the bundled model takes, and a few it does not),
    mutated like the parser's cases."""
    count = draw(st.integers(1, 2))
    texts = [draw(st.sampled_from(["a person walks forward.", "a person waves with the right hand.",
                                   "quelqu'un saute 🙂", "走路"])) for _ in range(count)]
    frames = [draw(st.sampled_from([36, 40, 44, 48, 20, 400])) for _ in range(count)]
    form = draw(st.sampled_from(["lines", "lines", "json", "mutated_lines", "mutated_json"]))
    if form in ("json", "mutated_json"):
        value = [{"text": t, "frames": f} for t, f in zip(texts, frames)]
        if form == "mutated_json":
            item = value[draw(st.integers(0, count - 1))]
            key = draw(st.sampled_from(["text", "frames"]))
            item[key] = draw(st.sampled_from([None, "", 48.5, "48", [48], {"a": 1}, -4]))
        return ".json", json.dumps(value).encode()
    lines = [f"{t}#{f}" for t, f in zip(texts, frames)]
    if form == "mutated_lines":
        index = draw(st.integers(0, count - 1))
        lines[index] = draw(st.sampled_from([f"#{frames[index]}", lines[index].replace("#", "##"), f"{texts[index]}#",
                                             f"{texts[index]}#4 8", f"\ufeff{lines[index]}", "\t" + lines[index] + "\r",
                                             "# a comment"]))
    return ".txt", "\n".join(lines).encode()


@fuzz_settings(20, whole_command=True)
@given(case=command_files())
def test_generate_on_fuzzed_prompts_files(tmp_path_factory, case):
    suffix, data = case
    folder = fresh_example_folder(tmp_path_factory.getbasetemp())
    path = folder / f"stream{suffix}"
    path.write_bytes(data)
    out = folder / "out"
    code, err = run_command_checked(["generate", f"--prompts={path}", f"--out={out}", "--formats=npy"],
                                    inputs=[path], out=out, names=[str(path)])
    event(f"exit {code}")
    if code == 0:
        summary = json.loads((out / "segments.json").read_text())
        assert [(s["text"], s["requested_frames"]) for s in summary["segments"]] == [
            (p.text, p.frames) for p in parse_prompts_file(path)]
