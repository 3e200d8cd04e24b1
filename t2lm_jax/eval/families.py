"""Judging text following by action family: does a segment do what its sentence says?

The detectors (one module per family, `t2lm_jax/eval/detectors/<name>.py`, on `t2lm_jax.eval.kinematics`)
say whether their family is present in joints [T, 22, 3] (metres, Y up, 20 fps), which attributes it shows
(under the corpus params' names and values: `{"hand": "left", "count": 3}`) and the numbers behind them.
This module judges expectations with them: `judge(joints, family, expected)` checks one sentence's
expectation; `calibrate(data_root, split)` runs every detector on every procedural motion of a corpus split
(recall against the true params, and how often each detector fires on other families). The families, their
attributes, side attributes and short names are the specs' (`t2lm_jax.families`). The text-following
protocol (prompt streams, generation, reports) is `t2lm_jax.eval.text_following`.

Tolerances of `judge` (the same for calibration and for generated motion):
  * categorical attributes (side, hand, direction, kind, path, position, ...): exact;
  * counts (waves, claps, punches, kicks, squats, bows, jumps, hops, side steps, raises): within +-1
    (COUNT_TOLERANCE); a detector that finds none of the action reports the family absent;
  * angles (turn angle_deg, walk/run turn_deg, degrees walked around a circle): within +-35 degrees
    (ANGLE_TOLERANCE_DEG), measured as the change of the facing angle over the segment;
  * ordinal bands (walking / running / sideways speed, jump height, squat depth, bow depth, kick height): the
    measured value's band; a value within ORDINAL_MARGIN (3 %, `t2lm_jax.eval.detection`) of a band edge also
    accepts the neighbouring band, because a few corpus motions lie there (running speed grows with the
    square root of body size in the generator, backward walking shortens steps by a random factor, so those
    bands overlap slightly).
Every detector threshold is a named constant of its module, chosen on the corpus `train` split and checked on
`test` and `val` (experiments/results/family_detectors.md), and looked at on a few generated motions so that
the measurement itself is robust to a model's hovering feet and jitter (never to make a sentence pass).
Detectors are discriminative where the movement differs: side_step needs the pelvis to (nearly) stop
between steps, walk_sideways needs it not to; raise_arms excludes waving and clapping; a stretch with the
arms up needs them up for 1.7 s. The one overlap left is physical: stretch arms_up is raising both arms up,
so raise_arms fires on it; `calibrate` reports how often each detector fires on every other family.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.eval.detection import ORDINAL_MARGIN, Detection, Judgement, stated_attributes
from t2lm_jax.eval.detectors import DETECTORS, detect_action, detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import family_names, spec
from t2lm_jax.families.compositions import composition_name, is_composition, split_name

# --- tolerances of the judge ---------------------------------------------------------------------------
COUNT_TOLERANCE = 1
ANGLE_TOLERANCE_DEG = 35.0
JUNCTION_TRIM = 4               # frames judged away at each junction of a stream (`text_following.judged_span`)


# --- the families' judged attributes, from their specs (t2lm_jax/families/<name>.py) ----------------------


def attributes(family: str) -> dict[str, Any]:
    """The family's judged attributes: name -> kind (a tuple of allowed values, "count" or "angle")."""
    return dict(spec(family).attributes)


def side_attribute(family: str) -> Optional[str]:
    """The attribute of the family that names a side ("left" / "right"), or None."""
    return spec(family).side_attribute


def short(family: str) -> str:
    """The family's column label."""
    return spec(family).short


# ----------------------------------------------------------------------------------------------------------
# detection


def _kinematics(joints_or_kinematics) -> Kinematics:
    if isinstance(joints_or_kinematics, Kinematics):
        return joints_or_kinematics
    return Kinematics.of(joints_or_kinematics)


def detect(joints_or_kinematics, family: str) -> Detection:
    """Runs one family's detector on joints [T, 22, 3] (or a `Kinematics`)."""
    if family not in family_names():
        raise T2LMError(f"unknown action family {family!r} (known: {', '.join(family_names())})")
    return DETECTORS[family](_kinematics(joints_or_kinematics))


def detect_all(joints_or_kinematics) -> dict[str, Detection]:
    """Every family's detector on one segment, by family name (the families that have a detector module:
    `detectors.DETECTORS`)."""
    kin = _kinematics(joints_or_kinematics)
    return {family: fn(kin) for family, fn in DETECTORS.items()}


# ----------------------------------------------------------------------------------------------------------
# judging one expectation


def check_expected(family: str, expected: Mapping[str, Any], where: str = "expected attributes") -> dict:
    """The expectation validated against the family spec's attributes: known family, known attribute names,
    allowed values (counts: int >= 1, angles: a number in 1..1080). T2LMError naming `where` otherwise.
    A composition ("walk+wave": a lower-region family and an upper-region one) takes each part's expectation
    under the part's name: {"walk": {"direction": "forward"}, "wave": {"hand": "right"}}."""
    if is_composition(family):
        return _check_composition(family, expected, where)
    if family not in family_names():
        raise T2LMError(f"{where}: unknown family {family!r} (known: {', '.join(family_names())})")
    if not isinstance(expected, Mapping):
        raise T2LMError(f"{where}: attributes must be an object, got {type(expected).__name__}")
    known = attributes(family)
    out = {}
    for name, value in expected.items():
        kind = known.get(name)
        if kind is None:
            raise T2LMError(f"{where}: {family} has no attribute {name!r} (known: {', '.join(known)})")
        if kind == "count":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise T2LMError(f"{where}: {family}.{name} must be an integer >= 1, got {value!r}")
            value = int(value)
        elif kind == "angle":
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not 1 <= value <= 1080:
                raise T2LMError(f"{where}: {family}.{name} must be degrees in 1..1080, got {value!r}")
            value = float(value) if not float(value).is_integer() else int(value)
        elif value not in kind:
            raise T2LMError(f"{where}: {family}.{name} must be one of {', '.join(kind)}, got {value!r}")
        out[name] = value
    return out


def composition_parts(family: str, where: str = "family") -> tuple[str, str]:
    """(lower, upper) of a composition name "lower+upper": known families of the regions "lower" (or "whole")
    and "upper"; T2LMError naming `where` otherwise."""
    try:
        lower, upper = split_name(family)
    except ValueError as error:
        raise T2LMError(f"{where}: {error}") from None
    for part, regions in ((lower, ("lower", "whole")), (upper, ("upper",))):
        if part not in family_names():
            raise T2LMError(f"{where}: {family!r}: unknown family {part!r} (known: {', '.join(family_names())})")
        if spec(part).region not in regions:
            raise T2LMError(f"{where}: {family!r}: {part} is a {spec(part).region}-body family; a composition is "
                            f"lower+upper (e.g. {composition_name('walk', 'wave')!r})")
    return lower, upper


def _check_composition(family: str, expected: Mapping[str, Any], where: str) -> dict:
    lower, upper = composition_parts(family, where)
    if not isinstance(expected, Mapping):
        raise T2LMError(f"{where}: attributes must be an object, got {type(expected).__name__}")
    unknown = sorted(set(expected) - {lower, upper})
    if unknown:
        raise T2LMError(f"{where}: the attributes of {family} are keyed by its parts {lower!r} and {upper!r}, "
                        f"got {unknown[0]!r}")
    return {part: check_expected(part, expected.get(part) or {}, where) for part in (lower, upper)}


def _compare(family: str, name: str, want, detection: Detection) -> Optional[str]:
    """None when the measured attribute matches `want` within the tolerances, else why not."""
    kind = attributes(family)[name]
    got = detection.attributes.get(name)
    if got is None:
        if name == "turn_side" and detection.attributes.get("path") == "straight":
            return f"{name}: expected {want}, measured a straight path"
        if name == "turn_deg" and detection.attributes.get("path") == "straight":
            return f"{name}: expected {want} deg, measured {detection.measurements.get('facing_change_deg', 0)} deg"
        return f"{name}: expected {want}, not measured"
    if kind == "count":
        if abs(int(got) - int(want)) > COUNT_TOLERANCE:
            return f"{name}: expected {want}, measured {got} (tolerance +-{COUNT_TOLERANCE})"
        return None
    if kind == "angle":
        if abs(float(got) - float(want)) > ANGLE_TOLERANCE_DEG:
            return f"{name}: expected {want} deg, measured {got} deg (tolerance +-{ANGLE_TOLERANCE_DEG:g})"
        return None
    if got == want or want in detection.accepts.get(name, ()):
        return None
    return f"{name}: expected {want}, measured {got}"


def judge(joints: np.ndarray, family: str, expected: Optional[Mapping[str, Any]] = None) -> Judgement:
    """Does this segment (joints [T, 22, 3]) show `family` with the `expected` attributes (only those the
    sentence states)? Pass = the family's detector finds it and every expected attribute matches within the
    tolerances of the module docstring; the reason names every mismatch with its measurement."""
    expected = check_expected(family, {} if expected is None else expected)
    if is_composition(family):
        return _judge_composition(_kinematics(joints), family, expected)
    detection = detect(joints, family)
    if not detection.present:
        return Judgement(family, expected, False, f"{family} not detected: {detection.summary}", detection)
    problems = [p for p in (_compare(family, name, want, detection) for name, want in expected.items()) if p]
    if problems:
        return Judgement(family, expected, False, "; ".join(problems) + f" ({detection.summary})", detection)
    return Judgement(family, expected, True, detection.summary, detection)


def _judge_composition(kin: Kinematics, family: str, expected: dict) -> Judgement:
    """Both parts on the same segment, each by its action detector (`detectors.detect_action`: an upper
    family's action whatever the legs do; a lower family's own detector)."""
    lower, upper = split_name(family)
    detections = {part: detect_action(part)(kin) for part in (lower, upper)}
    problems = []
    for part, detection in detections.items():
        if not detection.present:
            problems.append(f"{part} not detected: {detection.summary}")
            continue
        problems += [f"{part}.{p}" for p in (_compare(part, name, want, detection)
                                             for name, want in expected[part].items()) if p]
    combined = Detection(family, all(d.present for d in detections.values()),
                         {part: dict(d.attributes) for part, d in detections.items()},
                         {part: dict(d.measurements) for part, d in detections.items()},
                         "; ".join(f"{part}: {d.summary}" for part, d in detections.items()),
                         {f"{part}.{k}": tuple(v) for part, d in detections.items() for k, v in d.accepts.items()})
    if problems:
        return Judgement(family, expected, False, "; ".join(problems), combined)
    return Judgement(family, expected, True, combined.summary, combined)


def expected_from_params(family: str, params: Mapping[str, Any]) -> dict:
    """Every judged attribute a corpus motion's params state (for calibration): the detector module's
    `expected_from_params` where it has one (walk and run: the turn side and angle only for turning paths;
    stretch: the side only for side bends), else every spec attribute the params state (not None; the
    walk's foot steps and the squat's arms are no spec attributes, so not judged)."""
    if is_composition(family):
        lower, upper = composition_parts(family, where=f"params of a {family} motion")
        return {part: expected_from_params(part, params.get(part) or {}) for part in (lower, upper)}
    if family not in family_names():
        raise T2LMError(f"unknown family {family!r}")
    rule = getattr(detector(family), "expected_from_params", None)
    out = rule(dict(params)) if rule is not None else stated_attributes(family, params)
    return check_expected(family, out, where=f"params of a {family} motion")


# ----------------------------------------------------------------------------------------------------------
# calibration on ground truth


def _procedural_motions(data_root, split: str) -> list[tuple[str, str, dict]]:
    """(ID, family, params) of the procedural motions of a corpus split (metadata.json)."""
    from t2lm_jax.data import humanml3d as hml
    from t2lm_jax.files import read_json

    root = Path(data_root)
    ids = hml.read_split(root, split)
    metadata = read_json(root / "metadata.json", "--data metadata file")
    motions = metadata.get("motions")
    if not isinstance(motions, dict):
        raise T2LMError(f"{root / 'metadata.json'}: no 'motions' object")
    out = []
    for motion_id in ids:
        record = motions.get(motion_id)
        if not isinstance(record, dict) or record.get("source") != "procedural":
            continue
        if record.get("family") not in family_names():
            raise T2LMError(f"{root / 'metadata.json'}: {motion_id} has unknown family {record.get('family')!r}")
        out.append((motion_id, record["family"], dict(record.get("params") or {})))
    if not out:
        raise T2LMError(f"{root}: split {split!r} has no procedural motions (metadata.json source 'procedural')")
    return out


def calibrate(data_root, split: str = "test", progress: bool = False) -> dict:
    """Every detector on every procedural motion of a corpus split (new_joints, metadata.json).

    Returns {"data", "split", "motions", "families": {family: {"motions", "detected", "passed", "recall",
    "detected_rate", "attributes": {name: [correct, judged]}}}, "fires": {detector: {true family: motions it
    fired on}}, "precision": {detector: share of its firings on its own family}, "failures": [{"id",
    "family", "expected", "reason"}]}. recall = family detected and every attribute its params state
    (`expected_from_params`) within the tolerances."""
    from tqdm.auto import tqdm

    from t2lm_jax.data import humanml3d as hml

    motions = _procedural_motions(data_root, split)
    names = tuple(DETECTORS)
    for family in sorted({family for _, family, _ in motions} - set(names)):
        detector(family)  # a family of the corpus whose detector module is missing: its T2LMError
    families = {f: {"motions": 0, "detected": 0, "passed": 0, "attributes": {}} for f in names}
    fires = {f: {g: 0 for g in names} for f in names}
    failures = []
    for motion_id, family, params in tqdm(motions, desc=f"calibrating on {split}", disable=not progress):
        kin = Kinematics.of(hml.read_joints(data_root, motion_id))
        detections = detect_all(kin)
        for name, detection in detections.items():
            fires[name][family] += int(detection.present)
        expected = expected_from_params(family, params)
        row = families[family]
        row["motions"] += 1
        detection = detections[family]
        if not detection.present:
            failures.append({"id": motion_id, "family": family, "expected": expected,
                             "reason": f"{family} not detected: {detection.summary}"})
            continue
        row["detected"] += 1
        problems = []
        for name, want in expected.items():
            problem = _compare(family, name, want, detection)
            counts = row["attributes"].setdefault(name, [0, 0])
            counts[0] += problem is None
            counts[1] += 1
            if problem:
                problems.append(problem)
        if problems:
            failures.append({"id": motion_id, "family": family, "expected": expected,
                             "reason": "; ".join(problems) + f" ({detection.summary})"})
        else:
            row["passed"] += 1
    for row in families.values():
        row["recall"] = row["passed"] / row["motions"] if row["motions"] else None
        row["detected_rate"] = row["detected"] / row["motions"] if row["motions"] else None
    precision = {}
    for name in names:
        total = sum(fires[name].values())
        precision[name] = fires[name][name] / total if total else None
    return {"data": str(data_root), "split": split, "motions": len(motions), "families": families, "fires": fires,
            "precision": precision, "failures": failures, "tolerances": tolerances()}


def split_sources(data_root, split: str) -> set:
    """The metadata.json sources ("procedural", "composition", ...) of the motions of a corpus split."""
    from t2lm_jax.data import humanml3d as hml
    from t2lm_jax.files import read_json

    root = Path(data_root)
    ids = hml.read_split(root, split)
    records = read_json(root / "metadata.json", "--data metadata file").get("motions") or {}
    return {records[m].get("source") for m in ids if isinstance(records.get(m), dict)}


def calibrate_compositions(data_root, split: str = "test", progress: bool = False) -> dict:
    """Every composed motion (metadata source "composition") of a corpus split judged by both parts' action
    detectors against its params (`judge`). Returns {"data", "split", "motions", "pairs": {"lower+upper":
    {"motions", "lower", "upper", "both", "held_out"}}, "failures": [{"id", "family", "expected", "reason"}]}
    (counts of motions whose lower part / upper part / both passed)."""
    from tqdm.auto import tqdm

    from t2lm_jax.data import humanml3d as hml
    from t2lm_jax.files import read_json

    root = Path(data_root)
    ids = hml.read_split(root, split)
    records = read_json(root / "metadata.json", "--data metadata file").get("motions") or {}
    motions = [(motion_id, records[motion_id]) for motion_id in ids
               if isinstance(records.get(motion_id), dict) and records[motion_id].get("source") == "composition"]
    if not motions:
        raise T2LMError(f"{root}: split {split!r} has no composed motions (metadata.json source 'composition')")
    pairs, failures = {}, []
    for motion_id, record in tqdm(motions, desc=f"compositions of {split}", disable=not progress):
        family = record["family"]
        lower, upper = composition_parts(family, where=f"{root / 'metadata.json'}: {motion_id}")
        expected = expected_from_params(family, record.get("params") or {})
        judgement = judge(hml.read_joints(root, motion_id), family, expected)
        row = pairs.setdefault(family, {"motions": 0, "lower": 0, "upper": 0, "both": 0,
                                        "held_out": bool(record.get("held_out"))})
        row["motions"] += 1
        if judgement.passed:
            row["lower"] += 1
            row["upper"] += 1
            row["both"] += 1
            continue
        reasons = judgement.reason.split("; ")
        row["lower"] += not any(r.startswith(f"{lower} ") or r.startswith(f"{lower}.") for r in reasons)
        row["upper"] += not any(r.startswith(f"{upper} ") or r.startswith(f"{upper}.") for r in reasons)
        failures.append({"id": motion_id, "family": family, "expected": expected, "reason": judgement.reason})
    return {"data": str(data_root), "split": split, "motions": len(motions), "pairs": pairs, "failures": failures}


def composition_calibration_markdown(result: dict, title: Optional[str] = None) -> str:
    """Markdown table of a `calibrate_compositions` result: per pair the share of motions whose lower part,
    upper part and both passed, and every failure."""
    title = title or f"Compositions on {result['data']} ({result['split']})"
    rows = result["pairs"]
    total = {key: sum(row[key] for row in rows.values()) for key in ("motions", "lower", "upper", "both")}
    lines = [f"## {title}", "",
             f"{result['motions']} composed motions, each judged by the upper family's action detector and the "
             f"lower family's detector on the whole motion, against its params.", "",
             "| pair | held out | motions | lower part | upper part | both |", "|---|---|---:|---:|---:|---:|"]
    for family in sorted(rows):
        row = rows[family]
        n = row["motions"]
        lines.append(f"| {family} | {'yes' if row['held_out'] else ''} | {n} | {_pct(row['lower'] / n)} | "
                     f"{_pct(row['upper'] / n)} | {_pct(row['both'] / n)} |")
    n = max(total["motions"], 1)
    lines.append(f"| all | | {total['motions']} | {_pct(total['lower'] / n)} | {_pct(total['upper'] / n)} | "
                 f"{_pct(total['both'] / n)} |")
    failures = result["failures"]
    lines += ["", f"Failures ({len(failures)}):" if failures else "Failures: none.", ""]
    for failure in failures:
        lines.append(f"- {failure['id']} ({failure['family']}, {json.dumps(failure['expected'])}): {failure['reason']}")
    return "\n".join(lines) + "\n"


def tolerances() -> dict:
    return {"count": COUNT_TOLERANCE, "angle_deg": ANGLE_TOLERANCE_DEG, "ordinal_margin": ORDINAL_MARGIN,
            "junction_trim_frames": JUNCTION_TRIM}


def _pct(value) -> str:
    return "–" if value is None else f"{100 * value:.1f} %"


def calibration_markdown(result: dict, title: Optional[str] = None) -> str:
    """Markdown tables of a `calibrate` result: recall per family (with per-attribute accuracy), the
    confusion table (share of each true family's motions a detector fires on) and every failure."""
    title = title or f"Family detectors on {result['data']} ({result['split']})"
    families = result["families"]
    lines = [f"## {title}", "",
             f"{result['motions']} procedural motions. Recall = family detected and every attribute of its params "
             f"judged correct (counts +-{COUNT_TOLERANCE}, angles +-{ANGLE_TOLERANCE_DEG:g} deg, ordinal bands with a "
             f"{100 * ORDINAL_MARGIN:g} % edge margin).", "",
             "| family | motions | detected | recall | precision | attributes (correct / judged) |",
             "|---|---:|---:|---:|---:|---|"]
    names = [name for name in family_names() if name in families]
    for name in names:
        row = families[name]
        if not row["motions"] and not sum(result["fires"][name].values()):
            continue
        attributes = ", ".join(f"{a} {c}/{n}" for a, (c, n) in row["attributes"].items()) or "–"
        lines.append(f"| {name} | {row['motions']} | {_pct(row['detected_rate'])} | {_pct(row['recall'])} | "
                     f"{_pct(result['precision'][name])} | {attributes} |")
    present = [g for g in names if families[g]["motions"]]
    lines += ["", "Confusion: share of the motions of each true family (columns) that each detector (rows) fires on; "
              "precision = share of a detector's firings that are on its own family.", "",
              "| detector \\ true | " + " | ".join(short(g) for g in present) + " |",
              "|---|" + "---:|" * len(present)]
    for name in names:
        cells = []
        for g in present:
            share = result["fires"][name][g] / families[g]["motions"]
            text = f"{share:.2f}" if share else "."
            cells.append(f"**{text}**" if g == name else text)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    failures = result["failures"]
    lines += ["", f"Failures ({len(failures)}):" if failures else "Failures: none.", ""]
    for failure in failures:
        lines.append(f"- {failure['id']} ({failure['family']}, {json.dumps(failure['expected'])}): {failure['reason']}")
    return "\n".join(lines) + "\n"


__all__ = [
    "ANGLE_TOLERANCE_DEG", "COUNT_TOLERANCE", "JUNCTION_TRIM", "attributes", "calibrate", "calibrate_compositions",
    "calibration_markdown", "check_expected", "composition_calibration_markdown", "composition_parts", "detect", "detect_all", "expected_from_params", "judge", "short", "side_attribute",
    "tolerances",
]
