//! Gaussian process regression (being written)
