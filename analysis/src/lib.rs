//! Contact-network analysis.
