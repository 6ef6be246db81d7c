"""The applications of the paper on a user's sequences: reconstruction (feed-forward,
optionally refined by fitting), motion retargeting (a code swap), temporal completion and
future prediction (fitting with frame masks), with translation recovery and sequences of
any length (overlapping windows)."""
