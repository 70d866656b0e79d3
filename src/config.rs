//! Config layer.
