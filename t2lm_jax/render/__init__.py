"""Pictures of motions: stick-figure PNG strips and animated GIFs."""

from t2lm_jax.render.stick import gif_stride, render_gif, render_strip

__all__ = ["gif_stride", "render_gif", "render_strip"]
