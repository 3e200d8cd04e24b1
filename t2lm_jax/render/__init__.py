"""Pictures of motions: stick-figure PNG strips, animated GIFs and MP4 videos; the HTML viewer."""

from t2lm_jax.render.stick import gif_stride, render_gif, render_mp4, render_strip

__all__ = ["gif_stride", "render_gif", "render_mp4", "render_strip"]
