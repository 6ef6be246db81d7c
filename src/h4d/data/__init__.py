"""CMU-Open4D: the dataset folder (clips, identities, splits, windows, stored evaluation
point clouds), its builder, and the torch Dataset that reads it (see PROTOCOL.md)."""
