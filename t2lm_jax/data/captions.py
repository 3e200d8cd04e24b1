"""The captions of a HumanML3D-layout folder: texts/ID.txt, one caption per line as
``caption#word/POS word/POS ...#start#end`` (seconds; ``0.0#0.0`` is the whole clip, else frames
[int(start*20), int(end*20))), read into `Caption`s (`read_texts`, `parse_text_line`) and written back
(`write_texts`); `Caption.mirrored` swaps the side words for a mirrored motion.

`t2lm_jax.data.humanml3d` (the folder as a whole) re-exports these names.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import sys
from pathlib import Path
from typing import Optional, Sequence, Union

from t2lm_jax.errors import T2LMError
from t2lm_jax.files import write_bytes_atomic

FPS = 20

PathLike = Union[str, os.PathLike]


def split_token(token: str) -> tuple[str, str]:
    """'word/POS' -> ('word', 'POS'), splitting at the last '/'."""
    word, sep, pos = token.rpartition("/")
    if not sep:
        raise T2LMError(f"token {token!r} has no '/' (expected word/POS)")
    return word, pos


def token_words(tokens: Sequence[str]) -> list[str]:
    """The words of 'word/POS' tokens."""
    return [split_token(t)[0] for t in tokens]


def token_pos_tags(tokens: Sequence[str]) -> list[str]:
    """The POS tags of 'word/POS' tokens."""
    return [split_token(t)[1] for t in tokens]


# Side words and their mirror images (`Caption.mirrored`), each pair swapped both ways.
MIRROR_WORD_PAIRS = (
    ("left", "right"),
    ("leftward", "rightward"),
    ("leftwards", "rightwards"),
    ("leftmost", "rightmost"),
    ("lefthand", "righthand"),  # HumanML3D's token of "left-hand" (its script drops hyphens)
    ("lefthanded", "righthanded"),
    ("clockwise", "counterclockwise"),
)
# Other spellings of counterclockwise, mirrored one way (see `Caption.mirrored`).
MIRROR_ONE_WAY = {"anticlockwise": "clockwise", "anti-clockwise": "clockwise", "counter-clockwise": "clockwise",
                  "counter clockwise": "clockwise"}
_MIRROR_MAP = {**{a: b for a, b in MIRROR_WORD_PAIRS}, **{b: a for a, b in MIRROR_WORD_PAIRS}, **MIRROR_ONE_WAY}
# Longest first, so "counter-clockwise" is one match and not "counter-" + "clockwise". Word boundaries
# treat a hyphen as a break: "left-handed" contains the side word "left".
_MIRROR_TEXT_RE = re.compile(
    r"\b(?:" + "|".join(re.escape(w).replace(r"\ ", r"\s+") for w in sorted(_MIRROR_MAP, key=len, reverse=True))
    + r")\b", re.IGNORECASE)


def _with_case(word: str, like: str) -> str:
    """`word` in the letter case of `like`: lower, Capitalised or UPPER."""
    if like.isupper() and len(like) > 1:
        return word.upper()
    if like[:1].isupper():
        return word[:1].upper() + word[1:]
    return word


def _mirror_word(word: str) -> str:
    """The mirror image of one side word (any case; other words unchanged)."""
    key = re.sub(r"\s+", " ", word.lower())
    return _with_case(_MIRROR_MAP[key], word) if key in _MIRROR_MAP else word


@dataclasses.dataclass(frozen=True)
class Caption:
    """One line of a texts/ID.txt file.

    Attributes:
      caption: the sentence.
      tokens: 'word/POS' tokens (spaCy lemma and coarse POS in HumanML3D).
      start_s, end_s: seconds; both 0.0 means the whole clip (NaN in a file reads as 0.0).
    """

    caption: str
    tokens: tuple[str, ...] = ()
    start_s: float = 0.0
    end_s: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "tokens", tuple(self.tokens))
        object.__setattr__(self, "start_s", float(self.start_s))
        object.__setattr__(self, "end_s", float(self.end_s))

    @property
    def words(self) -> list[str]:
        return token_words(self.tokens)

    @property
    def pos_tags(self) -> list[str]:
        return token_pos_tags(self.tokens)

    @property
    def is_whole_clip(self) -> bool:
        return self.start_s == 0.0 and self.end_s == 0.0

    def frame_range(self, fps: int = FPS) -> Optional[tuple[int, int]]:
        """(int(start*fps), int(end*fps)) as the reference slices it, or None for the whole clip."""
        if self.is_whole_clip:
            return None
        # A time too large for a frame index (1e308 s: inf frames) lies past the end of any motion.
        return int(min(self.start_s * fps, sys.maxsize)), int(min(self.end_s * fps, sys.maxsize))

    def mirrored(self) -> "Caption":
        """The caption of the left-right mirrored motion (HumanML3D's "M" files): every side word swapped.

        Side words (`MIRROR_WORD_PAIRS`: left/right, leftward(s)/rightward(s), leftmost/rightmost,
        clockwise/counterclockwise, ...) are swapped in the text and in the tokens, in any case
        ("Left" -> "Right", "LEFT" -> "RIGHT") and inside hyphenated words ("left-handed" ->
        "right-handed"; HumanML3D's tokens drop the hyphen: "lefthanded" -> "righthanded"). The other
        spellings of counterclockwise ("anticlockwise", "anti-clockwise", "counter-clockwise", "counter
        clockwise") mirror to "clockwise", whose mirror is the canonical "counterclockwise": `mirrored`
        is an involution on every caption that spells it "counterclockwise". Like HumanML3D's script,
        it swaps "right" in every sense ("right away" too).
        """
        text = _MIRROR_TEXT_RE.sub(lambda m: _mirror_word(m.group(0)), self.caption)
        tokens, index = [], 0
        while index < len(self.tokens):
            word, pos = split_token(self.tokens[index])
            if word.lower() == "counter" and index + 1 < len(self.tokens):
                following, following_pos = split_token(self.tokens[index + 1])
                if following.lower() == "clockwise":  # "counter clockwise" -> "clockwise"
                    tokens.append(f"{_with_case('clockwise', following)}/{following_pos}")
                    index += 2
                    continue
            tokens.append(f"{_MIRROR_TEXT_RE.sub(lambda m: _mirror_word(m.group(0)), word)}/{pos}")
            index += 1
        return Caption(text, tuple(tokens), self.start_s, self.end_s)

    def to_line(self) -> str:
        """The caption as one HumanML3D text line (no newline)."""
        return f"{self.caption}#{' '.join(self.tokens)}#{self.start_s!r}#{self.end_s!r}"


def _caption_problem(caption: Caption) -> Optional[str]:
    """Why `caption` cannot be written as one text line, or None."""
    if not isinstance(caption, Caption):
        return f"expected a Caption, got {type(caption).__name__}"
    if not caption.caption.strip():
        return "empty caption"
    if any(ch in caption.caption for ch in "#\n\r"):
        return f"caption {caption.caption!r} contains '#' or a line break"
    for token in caption.tokens:
        if not token or any(ch in token for ch in "# \t\n\r"):
            return f"token {token!r} is empty or contains '#' or whitespace"
        if "/" not in token:
            return f"token {token!r} has no '/' (expected word/POS)"
    for name, value in (("start", caption.start_s), ("end", caption.end_s)):
        if not math.isfinite(value) or value < 0:
            return f"{name} {value!r} must be a finite number of seconds >= 0"
    return None


def parse_text_line(line: str, path: PathLike = "<text>", lineno: int = 0) -> Caption:
    """Parses ``caption#tokens#start#end``; errors name `path` and `lineno` (1-based)."""
    where = f"{path}:{lineno}"
    fields = line.strip().split("#")
    if len(fields) != 4:
        raise T2LMError(
            f"{where}: expected 4 '#'-separated fields (caption#tokens#start#end), got {len(fields)}"
        )
    caption, token_field, start_field, end_field = fields
    if not caption.strip():
        raise T2LMError(f"{where}: empty caption")
    tokens = tuple(token_field.split())
    for token in tokens:
        if "/" not in token:
            raise T2LMError(f"{where}: token {token!r} has no '/' (expected word/POS)")
    times = []
    for name, field in (("start", start_field), ("end", end_field)):
        try:
            value = float(field)
        except ValueError:
            raise T2LMError(f"{where}: {name} time {field!r} is not a number") from None
        if math.isnan(value):
            value = 0.0  # the reference loader reads NaN as 0
        if math.isinf(value) or value < 0:
            raise T2LMError(f"{where}: {name} time {field!r} must be finite and >= 0")
        times.append(value)
    return Caption(caption=caption, tokens=tokens, start_s=times[0], end_s=times[1])


def read_texts(path: PathLike) -> list[Caption]:
    """All captions of one texts/ID.txt file (blank lines skipped)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (Windows editors) is not caption text
    except FileNotFoundError:
        raise T2LMError(f"{path}: text file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise T2LMError(f"{path}: cannot read text file ({error})") from None
    return [
        parse_text_line(line, path, lineno)
        for lineno, line in enumerate(text.splitlines(), start=1)
        if line.strip()
    ]


def write_texts(path: PathLike, captions: Sequence[Caption]) -> None:
    """Writes captions one per line (atomically: a temporary file then a rename)."""
    path = Path(path)
    check_captions(captions, str(path))
    write_bytes_atomic(path, "".join(c.to_line() + "\n" for c in captions).encode("utf-8"))


def check_captions(captions: Sequence[Caption], where: str) -> None:
    if isinstance(captions, (str, Caption)) or not len(captions):
        raise T2LMError(f"{where}: needs a non-empty list of captions")
    for index, caption in enumerate(captions):
        problem = _caption_problem(caption)
        if problem:
            raise T2LMError(f"{where}: caption {index}: {problem}")
