"""Auto-decoding and per-frame fitting: codes optimised against observations with the
decoder frozen (h4d.fit.autodecode), the Gaussian pose prior (h4d.fit.prior), the
per-frame body fit and the interpolation / extrapolation baselines (h4d.fit.baselines)."""
