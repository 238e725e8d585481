//! Adam optimiser.
