"""Live mode: one character that keeps moving forever, performing the sentences it is given as they come.

    from t2lm_jax.generate import Generator
    from t2lm_jax.live import LiveSession
    session = LiveSession(Generator.load(), seed=0)
    chunk = session.next_frames(40)              # idle motion until something is submitted
    number = session.submit("a person waves with the right hand", 60)
    while session.sentence(number).status != "done":
        chunk = session.next_frames(40)          # chunk.features [n, D], chunk.joints [n, J, 3], chunk.start
        chunk.sentence, chunk.starts             # the sentence of every frame; sentences starting in it

What is produced. The session's motion is the concat decode (the T2LM way, `t2lm_jax.decode`) of one
unbounded code sequence: the code steps of its sentences, in order. A sentence is either submitted (`submit`)
or idle (`idle_text` for `idle_frames`, performed whenever nothing is queued). Its codes are sampled on their
own by the model's sampler (`Generator.sentence_codes` of that one sentence) with the key
`sentence_key(seed, number)` = fold_in(PRNGKey(seed), number), number = the sentence's position in the log
(from 0). Frames come out in order through `next_frames`: the features of frames [start, start + n) of that
decode (computed window by window from the codes they can see: `MotionDecoder.decode_span`, equal to the
one-shot decode of the whole sequence up to float rounding) and the joints of those features, the root's
trajectory integrated across chunks from a running state (`RootState`: what `features_to_joints` of the whole
history gives, without keeping the history).

When a submitted sentence starts (the latency). Frame f of the decode depends on code steps up to f // l + r
(r = the decoder's receptive field, `MotionDecoder.receptive_field`, in code steps; l frames per step). With
D code steps decoded, the codes [0, D + r) are fixed for good: changing any of them would change a frame
already produced. A sentence submitted then starts at code step
    max(D + r, the end of the last submitted sentence before it)     (D + r read as 0 while D = 0),
and the idle sentences that lie (wholly or partly) past that step are cut there: an idle sentence keeps the
code steps before the cut (its first `frames` frames of what was sampled for idle_frames), the ones past it
are dropped, their numbers reused. D = ceil(produced frames / l) (the session decodes only the code steps a
call asks for), so with nothing else queued a sentence submitted after n > 0 frames were produced starts at
frame l * (ceil(n / l) + r), r * l to r * l + l - 1 frames after the last frame produced (88 to 91 frames,
4.4 to 4.55 s of motion, for r = 22, l = 4), whatever idle_frames is; one submitted before the first frame
starts at 0. A submitted sentence is never cut: one submitted after it waits until it has played.
`next_start_frame()` gives the frame a sentence submitted now would start at.

Determinism: the motion depends only on the seed, the idle sentence, and the submissions with the number of
frames produced before each (not on how the frames were pulled: chunk sizes and chunk_codes change nothing
but float rounding).

Memory: the code steps [D - r, sampled end) (the decoder's window and the sampled sentences ahead), fewer
than l frames decoded but not yet returned, the root state, and the sentence log (a few numbers per
sentence); no frames of the past.

Threads: `submit`, `next_frames`, `sentences` and the other accessors take one lock, so `submit` may be
called from another thread than `next_frames` (it waits while a chunk is being decoded).

Live mode always joins sentences by concat, whatever the generator's `method`.
"""

from __future__ import annotations

import dataclasses
import threading

import jax
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.generate import Generator, Prompt, check_seed
from t2lm_jax.motion.representation import FeatureLayout

# The `stand` family's example sentence (t2lm_jax/families/stand.py): the bundled demo model has no caption
# index to say which standing sentence it knows best, and this one is in its training captions' family.
DEFAULT_IDLE_TEXT = "a person stands still for a few seconds."
DEFAULT_IDLE_FRAMES = 40
DEFAULT_CHUNK_CODES = 16


def sentence_key(seed: int, number: int) -> jax.Array:
    """The sampler key of sentence `number` (from 0) of a live session with `seed`: fold_in(PRNGKey(seed),
    number)."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), number)


@dataclasses.dataclass(frozen=True)
class LiveSentence:
    """One sentence of a live session's log: its number (from 0, its position in the log), text, first frame
    `start`, `frames` performed (for an idle sentence cut short by a submission: the frames it kept),
    requested_frames (what was asked; frames is it rounded to whole code steps), whether it is an idle one,
    and its status when the log was read: "done" (all its frames produced), "playing" (some produced),
    "sampled" (codes sampled, no frame produced) or "queued" (submitted, codes not sampled yet). The start
    and frames of a sentence that is not idle never change; those of an idle one that has not started may
    still be cut by a submission."""

    number: int
    text: str
    start: int
    frames: int
    requested_frames: int
    idle: bool
    status: str

    @property
    def end(self) -> int:
        return self.start + self.frames

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class LiveChunk:
    """Frames [start, start + n) of a live session: features float32 [n, D] (HumanML3D, de-normalised),
    joints float32 [n, J, 3] (metres, Y up), sentence int32 [n] (the number of the sentence each frame
    belongs to) and starts: (frame, number) of every sentence whose first frame is in the chunk."""

    features: np.ndarray
    joints: np.ndarray
    start: int
    sentence: np.ndarray
    starts: tuple[tuple[int, int], ...]

    @property
    def num_frames(self) -> int:
        return int(self.features.shape[0])

    @property
    def end(self) -> int:
        return self.start + self.num_frames


@dataclasses.dataclass(frozen=True)
class RootState:
    """What recovering joints from features carries from one frame to the next (HumanML3D's
    `recover_root_rot_pos`, `motion.representation.recover_root`): the heading half-angle of the next frame
    (the sum of all root rotation velocities so far), the root's xz position at the last frame and the last
    frame's root xz velocity (the next frame's position step). float64; the zero state starts a motion."""

    angle: float = 0.0
    position: tuple[float, float] = (0.0, 0.0)
    velocity: tuple[float, float] = (0.0, 0.0)


def _rotate_inverse_heading(angle: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """qrot(qinv(q), v) for the heading quaternions q = (cos a, 0, sin a, 0) of half-angles a [T] and
    vectors [T, ..., 3] (the formula of `motion.rotations.qrot`, float64)."""
    q_w = np.cos(angle).reshape(angle.shape + (1,) * (vectors.ndim - 1))
    q_vec = np.zeros(angle.shape + (3,))
    q_vec[:, 1] = -np.sin(angle)
    q_vec = q_vec.reshape(angle.shape + (1,) * (vectors.ndim - 2) + (3,))
    q_vec = np.broadcast_to(q_vec, vectors.shape)
    uv = np.cross(q_vec, vectors)
    return vectors + 2.0 * (q_w * uv + np.cross(q_vec, uv))


def joints_of_chunk(features: np.ndarray, state: RootState, joints_num: int = 22) -> tuple[np.ndarray, RootState]:
    """(joints float32 [T, J, 3], the state after them) of the next T frames' features [T, D] of a motion
    whose earlier frames left `state`: over consecutive chunks, equal to `features_to_joints` of the whole
    features (up to its float32 rounding), computed in float64 from the chunk alone."""
    layout = FeatureLayout(joints_num)
    features = np.asarray(features, np.float64)
    if features.ndim != 2 or features.shape[1] != layout.dim:
        raise T2LMError(f"features must be [frames, {layout.dim}] for {joints_num} joints, got {features.shape}")
    if not len(features):
        return np.zeros((0, joints_num, 3), np.float32), state
    rot_velocity = features[:, 0]
    angle = state.angle + np.concatenate([[0.0], np.cumsum(rot_velocity[:-1])])
    velocity = np.concatenate([np.asarray(state.velocity, np.float64)[None], features[:-1, 1:3]], axis=0)
    step = np.stack([velocity[:, 0], np.zeros(len(velocity)), velocity[:, 1]], axis=-1)
    step = _rotate_inverse_heading(angle, step)
    position = np.cumsum(step, axis=0)
    position[:, 0] += state.position[0]
    position[:, 2] += state.position[1]
    position[:, 1] = features[:, 3]
    ric = features[:, layout.ric].reshape(len(features), joints_num - 1, 3)
    world = _rotate_inverse_heading(angle, ric) + (position * np.array([1.0, 0.0, 1.0]))[:, None, :]
    joints = np.concatenate([position[:, None, :], world], axis=1).astype(np.float32)
    after = RootState(float(angle[-1] + rot_velocity[-1]), (float(position[-1, 0]), float(position[-1, 2])),
                      (float(features[-1, 1]), float(features[-1, 2])))
    return joints, after


@dataclasses.dataclass
class _Entry:
    """A sentence of the log (mutable inside the session): start and steps in code steps."""

    number: int
    text: str
    start: int
    steps: int
    requested_frames: int
    idle: bool
    sampled: bool = False


class LiveSession:
    """A live motion of `generator`'s model (see the module docstring): idle sentences `idle_text` of
    `idle_frames` frames whenever nothing is queued, submitted sentences as soon as the decoder allows, frames
    in order from `next_frames`. seed: the sampler keys' root (`sentence_key`). chunk_codes: the most code
    steps one decoder window emits (its window is chunk_codes + 2r steps); `next_frames()` without a count
    returns chunk_codes * l frames."""

    def __init__(self, generator: Generator, seed: int = 0, idle_text: str = DEFAULT_IDLE_TEXT,
                 idle_frames: int = DEFAULT_IDLE_FRAMES, chunk_codes: int = DEFAULT_CHUNK_CODES):
        self.generator = generator
        self.seed = check_seed(seed, "live session: seed")
        if isinstance(chunk_codes, bool) or not isinstance(chunk_codes, (int, np.integer)) or chunk_codes < 1:
            raise T2LMError(f"live session: chunk_codes must be a positive integer, got {chunk_codes!r}")
        self.chunk_codes = int(chunk_codes)
        idle_text = idle_text.strip() if isinstance(idle_text, str) else idle_text
        self.idle_frames = generator.frames([Prompt(idle_text, idle_frames)], where=["live session: idle sentence"],
                                            blend_flag="live session: blend_frames")[0]
        self.idle_text = idle_text
        self.idle_requested_frames = int(idle_frames)
        decoder = generator.model.decoder
        self._decoder = decoder
        self.frames_per_code = decoder.frames_per_code
        self.receptive_field = decoder.receptive_field
        self.joints_num = generator.model.joints_num
        self._lock = threading.Lock()
        self._log: list[_Entry] = []
        self._codes = np.zeros((0, decoder.num_books), np.int32)  # code steps [self._base, self._sampled_end)
        self._base = 0
        self._decoded = 0  # code steps decoded (D)
        self._emitted = 0  # frames returned
        self._pending = None  # (features, joints, sentence) of decoded frames not returned yet
        self._root = RootState()
        self._playing = 0  # index in the log of the sentence of the next frame to decode
        self._sampled_count = 0  # the log's first entries whose codes are sampled
        self._submitted_end = 0  # the code step where the last submitted sentence ends
        self._last_number = -1  # the sentence of the last frame returned

    # -- the log

    @property
    def frames_produced(self) -> int:
        """Frames returned by `next_frames` so far (the next chunk's start)."""
        with self._lock:
            return self._emitted

    @property
    def buffered_code_steps(self) -> int:
        """Code steps the session holds: the decoder's left context and the sentences sampled ahead (at most
        2r + chunk_codes + the longest sentence)."""
        with self._lock:
            return len(self._codes)

    @property
    def sentences(self) -> list[LiveSentence]:
        """The sentence log: every sentence performed, playing, sampled ahead or queued, in order."""
        with self._lock:
            return [self._public(entry) for entry in self._log]

    def sentences_after(self, frame: int) -> list[LiveSentence]:
        """The sentences of the log that end after `frame` (e.g. the frames produced: what is playing, sampled
        ahead or queued), read from the end of the log."""
        with self._lock:
            found = []
            for entry in reversed(self._log):
                if (entry.start + entry.steps) * self.frames_per_code <= frame:
                    break
                found.append(self._public(entry))
            return found[::-1]

    def sentence(self, number: int) -> LiveSentence:
        """The log entry of sentence `number`; T2LMError if there is none (yet)."""
        with self._lock:
            if isinstance(number, bool) or not isinstance(number, (int, np.integer)) \
                    or not 0 <= number < len(self._log):
                raise T2LMError(f"live session: no sentence #{number!r} (the log has {len(self._log)})")
            return self._public(self._log[int(number)])

    def _public(self, entry: _Entry) -> LiveSentence:
        step = self.frames_per_code
        start, end = entry.start * step, (entry.start + entry.steps) * step
        if not entry.sampled:
            status = "queued"
        elif end <= self._emitted:
            status = "done"
        elif start < self._emitted:
            status = "playing"
        else:
            status = "sampled"
        return LiveSentence(entry.number, entry.text, start, end - start, entry.requested_frames, entry.idle, status)

    # -- submitting

    def _cut_step(self) -> int:
        """The code step a sentence submitted now starts at (module docstring)."""
        cut = self._decoded + self.receptive_field if self._decoded else 0
        return max(cut, self._submitted_end)

    def next_start_frame(self) -> int:
        """The frame a sentence submitted now would start at."""
        with self._lock:
            return self._cut_step() * self.frames_per_code

    def submit(self, text: str, frames: int) -> int:
        """Queues a sentence (text, length in frames at 20 fps, the generator's length policy) and returns its
        number; it starts at `next_start_frame()` as it was just before the call, idle sentences past that
        frame cut or dropped. T2LMError naming the sentence for an empty text or a length outside the model's
        range (nothing changes then)."""
        with self._lock:
            cut = self._cut_step()
            dropped = 0  # idle sentences at the end of the log that start at or after the cut
            while dropped < len(self._log) and self._log[-1 - dropped].idle and self._log[-1 - dropped].start >= cut:
                dropped += 1
            number = len(self._log) - dropped
            text = text.strip() if isinstance(text, str) else text
            generated = self.generator.frames([Prompt(text, frames)], where=[f"live sentence #{number}"],
                                              blend_flag="live session: blend_frames")[0]
            del self._log[number:]
            self._sampled_count = min(self._sampled_count, number)
            last = self._log[-1] if self._log else None
            if last is not None and last.idle and last.start + last.steps > cut:
                last.steps = cut - last.start
            start = last.start + last.steps if last is not None else 0
            if self._sampled_end() > start:  # only idle codes past the cut go
                self._codes = self._codes[:start - self._base]
            self._log.append(_Entry(number, text, start, generated // self.frames_per_code, int(frames), False))
            self._submitted_end = start + generated // self.frames_per_code
            return number

    # -- producing frames

    def _sampled_end(self) -> int:
        return self._base + len(self._codes)

    def _sample_next(self) -> None:
        """Samples the first queued sentence, or a new idle one when none is queued, after the sampled ones."""
        if self._sampled_count < len(self._log):
            entry = self._log[self._sampled_count]
            frames = entry.steps * self.frames_per_code
        else:
            entry = _Entry(len(self._log), self.idle_text, self._sampled_end(),
                           self.idle_frames // self.frames_per_code, self.idle_requested_frames, True)
            self._log.append(entry)
            frames = self.idle_frames
        codes = self.generator.sentence_codes([Prompt(entry.text, frames)], sentence_key(self.seed, entry.number))[0]
        codes = np.asarray(codes, np.int32)[:entry.steps]
        self._codes = np.concatenate([self._codes, codes], axis=0)
        entry.sampled = True
        self._sampled_count += 1

    def _decode_steps(self, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Decodes the next `steps` code steps: (features, joints, sentence numbers) of their frames."""
        radius, step = self.receptive_field, self.frames_per_code
        first, stop = self._decoded, self._decoded + steps
        while self._sampled_end() < stop + radius:
            self._sample_next()
        left = max(0, first - radius)
        window = self._codes[left - self._base:stop + radius - self._base]
        offset = (first - left) * step
        features = self._decoder.decode_span(window, offset, offset + steps * step)
        joints, self._root = joints_of_chunk(features, self._root, self.joints_num)
        numbers = np.empty(len(features), np.int32)
        frame = first * step
        while frame < stop * step:
            entry = self._log[self._playing]
            end = (entry.start + entry.steps) * step
            if end <= frame:
                self._playing += 1
                continue
            numbers[frame - first * step:min(end, stop * step) - first * step] = entry.number
            frame = min(end, stop * step)
        self._decoded = stop
        drop = max(0, stop - radius) - self._base
        if drop > 0:
            self._codes, self._base = self._codes[drop:], self._base + drop
        return features, joints, numbers

    def next_frames(self, max_frames: int | None = None) -> LiveChunk:
        """The next `max_frames` frames (default chunk_codes * l), in order after the last call's."""
        if max_frames is None:
            max_frames = self.chunk_codes * self.frames_per_code
        if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 1:
            raise T2LMError(f"live session: max_frames must be a positive integer, got {max_frames!r}")
        want = int(max_frames)
        with self._lock:
            parts = [self._pending] if self._pending is not None else []
            have = len(self._pending[0]) if self._pending is not None else 0
            try:
                while have < want:
                    steps = min(self.chunk_codes, -(-(want - have) // self.frames_per_code))
                    part = self._decode_steps(steps)
                    parts.append(part)
                    have += len(part[0])
            finally:  # frames decoded before an error (an interrupt) stay for the next call
                features, joints, numbers = (np.concatenate([part[i] for part in parts], axis=0) if parts else None
                                             for i in range(3))
                self._pending = (features, joints, numbers) if parts else None
            self._pending = None if have == want else (features[want:], joints[want:], numbers[want:])
            start = self._emitted
            self._emitted += want
            numbers = numbers[:want]
            previous = np.concatenate([[self._last_number], numbers[:-1]])
            starts = tuple((start + int(i), int(numbers[i])) for i in np.flatnonzero(numbers != previous))
            self._last_number = int(numbers[-1])
            return LiveChunk(features[:want], joints[:want], start, numbers, starts)


__all__ = ["LiveSession", "LiveChunk", "LiveSentence", "RootState", "joints_of_chunk", "sentence_key",
           "DEFAULT_IDLE_TEXT", "DEFAULT_IDLE_FRAMES", "DEFAULT_CHUNK_CODES"]
