"""Live mode (`t2lm_jax.live.LiveSession`) on the bundled demo model.

Properties: the frames a session returns are the concat decode of its sentences' codes (each re-sampled here
from the log with `sentence_key(seed, number)`), features within FEATURE_TOL of `Generator.decode` and joints
within JOINT_TOL metres of `features_to_joints` of the whole motion, whatever the chunk sizes; a submitted
sentence starts at l * (ceil(produced / l) + r) (idle sentences past it cut or dropped) or after the submitted
sentence before it; the log tiles the motion and matches every chunk's per-frame sentence numbers; same seed
and submissions, same motion; a bad submission is a T2LMError naming the sentence and changes nothing;
submitting from another thread while frames are pulled gives the same kind of motion.
"""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.families.stand import SPEC as STAND
from t2lm_jax.generate import Generator, Prompt
from t2lm_jax.live import DEFAULT_IDLE_TEXT, LiveSession, RootState, joints_of_chunk, sentence_key
from t2lm_jax.motion.representation import features_to_joints

FEATURE_TOL = 1e-4  # absolute, on de-normalised features (values up to a few units)
JOINT_TOL = 1e-4  # metres
WAVE = ("a person waves with the right hand.", 48)
JUMP = ("a person jumps up and down.", 56)


@pytest.fixture(scope="module")
def generator():
    return Generator.load()


def reference(generator: Generator, session: LiveSession, frames: int):
    """(features, joints) of the first `frames` frames of the one-shot concat decode of the session's sampled
    sentences, their codes sampled again from the log."""
    step = generator.model.frames_per_code
    codes = []
    for sentence in session.sentences:
        if sentence.status == "queued":
            break
        sampled = session.idle_frames if sentence.idle else sentence.frames
        drawn = generator.sentence_codes([Prompt(sentence.text, sampled)], sentence_key(session.seed, sentence.number))
        codes.append(drawn[0][:sentence.frames // step])
    features, _ = generator.decode(codes, "concat")
    assert len(features) >= frames
    return features[:frames], features_to_joints(features, joints_num=22)[:frames]


def run_script(session: LiveSession, pulls, submissions, total: int):
    """Pulls frames in sizes cycling through `pulls` (None: the default size), never past the next submission
    point, submitting (text, frames) at each (produced-frames, text, frames) of `submissions`, until `total`
    frames; returns the chunks and the numbers submitted."""
    chunks, numbers, pending = [], [], list(submissions)
    index = 0
    while session.frames_produced < total:
        while pending and session.frames_produced == pending[0][0]:
            _, text, frames = pending.pop(0)
            numbers.append(session.submit(text, frames))
        limit = (pending[0][0] if pending else total) - session.frames_produced
        size = pulls[index % len(pulls)]
        index += 1
        default = session.chunk_codes * session.frames_per_code
        chunk = session.next_frames() if size is None and default <= limit else session.next_frames(
            min(size or default, limit))
        chunks.append(chunk)
    return chunks, numbers


def joined(chunks):
    for before, after in itertools.pairwise(chunks):
        assert after.start == before.end
    return (np.concatenate([c.features for c in chunks]), np.concatenate([c.joints for c in chunks]),
            np.concatenate([c.sentence for c in chunks]))


def check_log(session: LiveSession, chunks, numbers_per_frame):
    """The log tiles [0, ...) in number order, and every frame's sentence number and every chunk's starts
    agree with it."""
    log = session.sentences
    assert [s.number for s in log] == list(range(len(log)))
    assert log[0].start == 0
    for before, after in itertools.pairwise(log):
        assert after.start == before.end and before.frames > 0
    expected = np.concatenate([np.full(s.frames, s.number) for s in log])[:len(numbers_per_frame)]
    np.testing.assert_array_equal(numbers_per_frame, expected)
    produced = len(numbers_per_frame)
    starts = [(s.start, s.number) for s in log if s.start < produced]
    assert [start for chunk in chunks for start in chunk.starts] == starts
    assert session.sentences_after(produced) == [s for s in log if s.end > produced]
    for s in log:
        status = ("done" if s.end <= produced else "playing" if s.start < produced else s.status)
        assert s.status == status


def test_default_idle_sentence_is_the_stand_family_example(generator):
    assert DEFAULT_IDLE_TEXT == STAND.example
    understood = generator.understand([DEFAULT_IDLE_TEXT])
    assert understood is None or understood[0].known is not False


def test_joints_of_chunks_equal_the_whole_recovery():
    rng = np.random.default_rng(0)
    features = rng.normal(size=(90, 263)).astype(np.float32)
    features[:, 0] *= 0.2  # turning fast, so the heading matters
    whole = features_to_joints(features, joints_num=22)
    state, pieces, start = RootState(), [], 0
    for size in (1, 7, 30, 2, 50):
        joints, state = joints_of_chunk(features[start:start + size], state)
        pieces.append(joints)
        start += size
    np.testing.assert_allclose(np.concatenate(pieces), whole, atol=JOINT_TOL, rtol=0)


def test_live_frames_are_the_concat_decode_for_any_chunking(generator):
    """Idle, WAVE submitted at frame 50 (cutting an idle sentence), JUMP at 100 (queued behind WAVE); the
    same motion for three chunkings, equal to the one-shot decode of the logged sentences' codes."""
    step, radius = generator.model.frames_per_code, generator.model.decoder.receptive_field
    submissions = [(50, *WAVE), (100, *JUMP)]
    total = 300
    outputs, logs = [], []
    for chunk_codes, pulls in ((4, [7, 13, 40]), (16, [None]), (64, [1, 3, 250])):
        session = LiveSession(generator, seed=3, chunk_codes=chunk_codes)
        chunks, numbers = run_script(session, pulls, submissions, total)
        features, joints, per_frame = joined(chunks)
        assert len(features) == total
        check_log(session, chunks, per_frame)
        log = session.sentences
        wave, jump = log[numbers[0]], log[numbers[1]]
        assert (wave.text, wave.frames, wave.idle) == (WAVE[0], 48, False)
        assert wave.start == step * (-(-50 // step) + radius)  # 140 for l = 4, r = 22
        assert jump.start == wave.end and jump.frames == 56
        cut = log[numbers[0] - 1]
        assert cut.idle and cut.end == wave.start and cut.frames < session.idle_frames  # an idle cut short
        assert all(s.idle for s in log if s.number not in numbers)
        ref_features, ref_joints = reference(generator, session, total)
        np.testing.assert_allclose(features, ref_features, atol=FEATURE_TOL, rtol=0)
        np.testing.assert_allclose(joints, features_to_joints(features, joints_num=22), atol=JOINT_TOL, rtol=0)
        np.testing.assert_allclose(joints, ref_joints, atol=JOINT_TOL, rtol=0)
        radius_codes = 2 * radius + chunk_codes + max(session.idle_frames, 56) // step
        assert session.buffered_code_steps <= radius_codes
        outputs.append(features)
        logs.append([(s.number, s.text, s.start, s.frames, s.idle) for s in log if s.start < total])
    for features, log in zip(outputs[1:], logs[1:]):
        np.testing.assert_allclose(features, outputs[0], atol=FEATURE_TOL, rtol=0)
        assert log == logs[0]


def test_same_seed_same_motion_other_seed_other(generator):
    def motion(seed):
        session = LiveSession(generator, seed=seed, chunk_codes=8)
        chunks, _ = run_script(session, [20], [(0, *WAVE), (20, *JUMP)], 120)
        return joined(chunks)[0], session.sentences

    first, log = motion(5)
    again, log_again = motion(5)
    np.testing.assert_array_equal(first, again)
    assert log == log_again
    assert log[0].text == WAVE[0] and log[0].start == 0  # submitted before the first frame: starts at 0
    other, _ = motion(6)
    assert np.abs(other - first).max() > 1e-2


def test_bad_submissions_name_the_sentence_and_change_nothing(generator):
    session = LiveSession(generator, seed=0)
    session.next_frames(12)
    before = session.sentences
    messages = []
    for text, frames, words in (("", 40, "empty text"), ("   ", 40, "empty text"),
                                ("a person walks", 4, "outside the trained range"),
                                ("a person walks", 10_000, "outside the trained range"),
                                ("a person walks", "forty", "integer"), ("a person walks", 40.0, "integer"),
                                ("a person walks", True, "integer")):
        with pytest.raises(T2LMError, match=words) as error:
            session.submit(text, frames)
        messages.append(str(error.value))
        assert "\n" not in messages[-1]
        assert session.sentences == before
    number = session.submit(*WAVE)
    assert all(message.startswith((f"live sentence #{number} ", f"live sentence #{number}:"))
               for message in messages), messages
    with pytest.raises(T2LMError, match="max_frames"):
        session.next_frames(0)
    with pytest.raises(T2LMError, match="idle sentence"):
        LiveSession(generator, idle_frames=8)
    with pytest.raises(T2LMError, match="idle sentence.*empty text"):
        LiveSession(generator, idle_text=" ")
    with pytest.raises(T2LMError, match="chunk_codes"):
        LiveSession(generator, chunk_codes=0)
    with pytest.raises(T2LMError, match="seed"):
        LiveSession(generator, seed=-1)
    with pytest.raises(T2LMError, match="no sentence #99"):
        session.sentence(99)


def test_submitting_from_another_thread_while_pulling(generator):
    session = LiveSession(generator, seed=11, chunk_codes=8)
    chunks, errors, until = [], [], []

    def consume():
        try:
            while not until or session.frames_produced < until[0]:
                chunks.append(session.next_frames(10))
        except Exception as error:  # reported below
            errors.append(error)

    consumer = threading.Thread(target=consume)
    consumer.start()
    numbers = []
    for text, frames in (WAVE, JUMP):
        while session.frames_produced < 40 * (len(numbers) + 1) and consumer.is_alive():
            time.sleep(0.002)
        numbers.append(session.submit(text, frames))
    until.append(session.sentence(numbers[-1]).end)
    consumer.join(timeout=120)
    assert not consumer.is_alive() and not errors
    features, joints, per_frame = joined(chunks)
    check_log(session, chunks, per_frame)
    log = session.sentences
    assert [log[n].text for n in numbers] == [WAVE[0], JUMP[0]]
    assert log[numbers[1]].start >= log[numbers[0]].end
    assert all(log[n].status == "done" for n in numbers)
    ref_features, _ = reference(generator, session, len(features))
    np.testing.assert_allclose(features, ref_features, atol=FEATURE_TOL, rtol=0)
    np.testing.assert_allclose(joints, features_to_joints(features, joints_num=22), atol=JOINT_TOL, rtol=0)
