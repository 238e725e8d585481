//! Losses of the appearance constraint (eq. 3).
