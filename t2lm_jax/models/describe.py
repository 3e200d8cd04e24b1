"""What a model folder knows, for `t2lm info --model=DIR` (and its --json): the families of its training
captions with their attributes and one example caption each, how many captions, its trained lengths, its
sampling defaults and the known / outside verdict's calibration (`t2lm_jax.models.caption_index`)."""

from __future__ import annotations

import dataclasses
from typing import Any

from t2lm_jax.models.bundle import T2LMModel
from t2lm_jax.sampler import SamplingConfig

FPS = 20


def describe_model(model: T2LMModel) -> dict[str, Any]:
    """The JSON description of a model: name, text backbone, frames, sampling defaults, and from its caption
    index (None fields without one) the captions, the families (single families with their attributes as the
    family specs define them; compositions; DeepMimic clips), the threshold and its calibration."""
    from t2lm_jax.families import family_names, spec
    from t2lm_jax.families.compositions import is_composition

    index = model.caption_index
    description: dict[str, Any] = {
        "model": str(model.folder) if model.folder is not None else None,
        "fingerprint": model.fingerprint,
        "text_backbone": model.text_backbone,
        "frames": {"min": int(model.min_frames), "max": int(model.max_frames), "per_code": model.frames_per_code,
                   "fps": FPS},
        "sampling_defaults": dataclasses.asdict(SamplingConfig()),
        "captions": None, "captions_indexed": None, "families": None, "compositions": None, "clips": None,
        "threshold": None, "calibration": None,
    }
    if index is None:
        return description
    known = index.families_known()
    families, compositions, clips = {}, {}, {}
    for name, entry in known.items():
        if name.startswith("clip "):
            clips[name[len("clip "):]] = {"captions": entry["captions"], "example": entry["example"]}
        elif is_composition(name):
            compositions[name] = {"captions": entry["captions"], "example": entry["example"]}
        else:
            attributes = entry["attributes"]
            if name in family_names():  # the spec's values: what the detector judges, in its order
                attributes = {key: list(kind) if isinstance(kind, tuple) else kind
                              for key, kind in spec(name).attributes.items()}
                summary = spec(name).summary
            else:
                summary = None
            families[name] = {"summary": summary, "attributes": attributes, "captions": entry["captions"],
                              "example": entry["example"]}
    description.update(captions=index.captions_total, captions_indexed=len(index.texts), families=families,
                       compositions=compositions, clips=clips, threshold=index.threshold,
                       calibration=index.calibration)
    return description


def _attribute_text(kind) -> str:
    return "/".join(kind) if isinstance(kind, list) else str(kind)


def description_lines(description: dict[str, Any]) -> list[str]:
    """`describe_model`'s description as the lines `t2lm info --model` prints."""
    frames = description["frames"]
    lines = [f"model {description['model'] or '(in memory)'}: text backbone {description['text_backbone']}, "
             f"sentences of {frames['min']}..{frames['max']} frames ({frames['min'] / FPS:.1f}-"
             f"{frames['max'] / FPS:.1f} s at {FPS} fps, multiples of {frames['per_code']})"]
    sampling = description["sampling_defaults"]
    lines.append(f"sampling defaults: {sampling['method']}, temperature {sampling['temperature']:g}, top_k "
                 f"{sampling['top_k']} (off when 0), top_p {sampling['top_p']:g} (off when 1)")
    if description["families"] is None:
        lines.append("no caption index (captions.safetensors): what it learned is not recorded; `t2lm export` "
                     "writes one")
        return lines
    families, compositions, clips = description["families"], description["compositions"], description["clips"]
    lines.append(f"trained on {description['captions']} captions ({description['captions_indexed']} kept in its "
                 f"index after merging near-duplicates): {len(families)} families, {len(compositions)} "
                 f"compositions, {len(clips)} motion-capture clips")
    if families:
        lines.append("families (attribute: values; example caption):")
        for name, entry in families.items():
            attributes = ", ".join(f"{key}: {_attribute_text(kind)}" for key, kind in entry["attributes"].items())
            lines.append(f"  {name:<14} {entry['summary'] or ''}{' — ' if entry['summary'] else ''}{attributes}")
            lines.append(f"  {'':<14} e.g. '{entry['example']}'")
    if compositions:
        lines.append(f"compositions (an upper-body action during a lower-body one): {', '.join(compositions)}")
    if clips:
        lines.append(f"motion-capture clips: {', '.join(clips)}")
    if not families and not compositions and not clips:
        lines.append("its captions carry no families (a HumanML3D-style corpus): it knows what its captions say")
    threshold = description["threshold"]
    if threshold is None:
        lines.append("known / outside verdict: not calibrated (experiments/understanding.py records a threshold)")
    else:
        calibration = description["calibration"] or {}
        rates = ""
        if "known_rate" in calibration:
            rates = (f": {100 * calibration['known_rate']:.1f} % of {calibration['known']} held-out sentences of "
                     f"its families known, {100 * calibration['outside_rate']:.1f} % of {calibration['outside']} "
                     f"sentences of other actions outside")
        lines.append(f"known / outside verdict: a sentence is known when its nearest caption scores >= "
                     f"{threshold:.3f}{rates}")
    return lines


__all__ = ["describe_model", "description_lines"]
