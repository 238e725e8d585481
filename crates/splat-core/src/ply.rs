//! 3DGS PLY files.
