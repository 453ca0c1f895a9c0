"""Clinical gait curves: full gait cycles per side in clinical conventions (issue 14)."""
