"""DPC: a learned feedback policy trained by differentiable predictive control."""
