"""The VQ-VAE reconstruction loss: features, recovered joints and velocities (jax.numpy, jit-able).

Terms (each a masked mean of an elementwise L1 or smooth-L1):
  features  on the normalised features [B, T, D] (all D channels, as T2M-GPT's ReConsLoss.forward);
  joints    on the joints [B, T, J, 3] (metres) recovered by `features_to_joints` from the
            de-normalised prediction and target (global positions, root included);
  pose      the mean SQUARED error (metres²) of the same joints with the root joint subtracted (root-aligned):
            the body pose alone, without the integrated root trajectory. L1 weighs every error alike, so a
            rare pose reconstructed as the common one (a raised arm decoded hanging: 0.3 m at the wrist)
            costs no more per unit than a 2 cm error elsewhere and such modes collapse; the square weighs
            it 200x more. Default weight 0 (the T2M-GPT loss);
  trajectory  the mean squared error of the root's path: its heading (radians, the running sum of the root
            rotation velocity, x2 for HumanML3D's half angles) and its x, z position (metres), both integrated
            over the window by `recover_root`. A small per-frame shrinkage of the rotation velocity (under L1,
            towards the common "no turn") adds up to a turn of 360 degrees decoded as 310; the integrated error
            is what a viewer sees. Default weight 0;
  velocity  `velocity_source`:
            "local_velocity" (default): the local-velocity channels [4+9(J-1) : 4+9(J-1)+3J] of the
              normalised features (unitless, like the features term);
            "joints": first differences of the recovered joints, metres per frame;
            "t2m_gpt": channels [4 : 4+3(J-1)] of the normalised features, which is what T2M-GPT's
              ReConsLoss.forward_vel really slices (the root-relative "ric" positions, despite its name).
Metrics: the loss, each (unweighted) term, and MPJPE in millimetres: the mean Euclidean distance of
the recovered global joints (not root-aligned, as HumanML3D-style evaluation reports it), plus
`mpjpe_root_aligned_mm` (root joint subtracted from both).

Masks: `mask` [B, T] (1 = real frame). Recovery integrates the root velocities forward in time, so a
valid frame depends on every earlier frame: mask padding only at the end of a sequence. A velocity
difference counts where both of its frames are valid.
"""

from __future__ import annotations

from typing import Mapping, Optional

import chex
import jax.numpy as jnp

from t2lm_jax.motion.representation import FeatureLayout, features_to_joints, recover_root, root_half_angles

DEFAULT_WEIGHTS = {"features": 1.0, "joints": 1.0, "velocity": 0.5, "pose": 0.0, "trajectory": 0.0}
VELOCITY_SOURCES = ("local_velocity", "joints", "t2m_gpt")
LOSS_KINDS = ("l1", "smooth_l1")


def elementwise_loss(diff, kind: str = "l1", beta: float = 1.0):
    """|d| for "l1"; PyTorch's SmoothL1Loss for "smooth_l1": 0.5 d^2 / beta where |d| < beta, else |d| - 0.5 beta."""
    if kind == "l1":
        return jnp.abs(diff)
    if kind == "smooth_l1":
        absolute = jnp.abs(diff)
        return jnp.where(absolute < beta, 0.5 * diff * diff / beta, absolute - 0.5 * beta)
    raise ValueError(f"loss kind must be one of {LOSS_KINDS}, got {kind!r}")


def masked_mean(values, mask=None):
    """Mean of `values` [B, T, ...] over the entries whose frame has mask [B, T] = 1 (plain mean if None)."""
    if mask is None:
        return jnp.mean(values)
    mask = mask.astype(values.dtype).reshape(mask.shape + (1,) * (values.ndim - 2))
    per_frame = values[0, 0].size  # entries per frame
    count = jnp.maximum(jnp.sum(mask) * per_frame, 1.0)
    return jnp.sum(values * mask) / count


def _norm(vectors):
    """Euclidean norm over the last axis, with a finite gradient at zero."""
    squared = jnp.sum(vectors * vectors, axis=-1)
    positive = squared > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squared, 1.0)), 0.0)


def _root_path(features):
    """[..., T, 3]: the root's heading (radians) and its x, z position (metres) from de-normalised features."""
    _, position = recover_root(features)
    heading = 2.0 * root_half_angles(features)  # unwrapped: a full turn is 2 pi
    return jnp.stack([heading, position[..., 0], position[..., 2]], axis=-1)


def reconstruction_loss(
    pred_norm,
    target_norm,
    mean,
    std,
    joints_num: int = 22,
    weights: Optional[Mapping[str, float]] = None,
    kind: str = "l1",
    mask=None,
    velocity_source: str = "local_velocity",
    beta: float = 1.0,
):
    """(loss, metrics) for normalised predicted and target features [B, T, D].

    `mean`, `std`: [D] statistics the features were normalised with. `weights`: dict with keys
    features, joints, velocity, pose, trajectory (missing keys take `DEFAULT_WEIGHTS`). `kind`: "l1" or "smooth_l1"
    (with `beta`). `mask`: [B, T] or None. Jit with `joints_num`, `kind`, `velocity_source` static.
    """
    layout = FeatureLayout(joints_num)
    pred_norm = jnp.asarray(pred_norm)
    target_norm = jnp.asarray(target_norm, pred_norm.dtype)
    chex.assert_rank(pred_norm, 3)
    chex.assert_equal_shape([pred_norm, target_norm])
    chex.assert_axis_dimension(pred_norm, 2, layout.dim)  # D of joints_num joints
    if velocity_source not in VELOCITY_SOURCES:
        raise ValueError(f"velocity_source must be one of {VELOCITY_SOURCES}, got {velocity_source!r}")
    unknown = set(weights or {}) - set(DEFAULT_WEIGHTS)
    if unknown:
        raise ValueError(f"unknown loss weights {sorted(unknown)} (known: {sorted(DEFAULT_WEIGHTS)})")
    weights = {**DEFAULT_WEIGHTS, **(weights or {})}
    if mask is not None:
        mask = jnp.asarray(mask, pred_norm.dtype)
        chex.assert_shape(mask, pred_norm.shape[:2])
    mean = jnp.asarray(mean, pred_norm.dtype)
    std = jnp.asarray(std, pred_norm.dtype)

    def term(a, b, term_mask):
        return masked_mean(elementwise_loss(a - b, kind, beta), term_mask)

    features_term = term(pred_norm, target_norm, mask)

    pred_joints = features_to_joints(pred_norm * std + mean, joints_num, length_bucket=None)
    target_joints = features_to_joints(target_norm * std + mean, joints_num, length_bucket=None)
    joints_term = term(pred_joints, target_joints, mask)
    pred_local = pred_joints - pred_joints[..., :1, :]
    target_local = target_joints - target_joints[..., :1, :]
    pose_term = masked_mean(jnp.square(pred_local - target_local), mask)
    trajectory_term = masked_mean(jnp.square(_root_path(pred_norm * std + mean) - _root_path(target_norm * std + mean)),
                                  mask)

    if velocity_source == "joints":
        step_mask = None if mask is None else mask[:, 1:] * mask[:, :-1]
        velocity_term = term(
            pred_joints[:, 1:] - pred_joints[:, :-1], target_joints[:, 1:] - target_joints[:, :-1], step_mask
        )
    else:
        channels = layout.local_velocity if velocity_source == "local_velocity" else layout.ric
        velocity_term = term(pred_norm[..., channels], target_norm[..., channels], mask)

    loss = (weights["features"] * features_term + weights["joints"] * joints_term
            + weights["velocity"] * velocity_term + weights["pose"] * pose_term
            + weights["trajectory"] * trajectory_term)

    distance = _norm(pred_joints - target_joints)  # [B, T, J]
    aligned_distance = _norm(pred_local - target_local)
    metrics = {
        "loss": loss,
        "features": features_term,
        "joints": joints_term,
        "velocity": velocity_term,
        "pose": pose_term,
        "trajectory": trajectory_term,
        "mpjpe_mm": 1000.0 * masked_mean(distance, mask),
        "mpjpe_root_aligned_mm": 1000.0 * masked_mean(aligned_distance, mask),
    }
    return loss, metrics


__all__ = ["reconstruction_loss", "elementwise_loss", "masked_mean", "DEFAULT_WEIGHTS", "VELOCITY_SOURCES"]
