//! Safety supervisor state machine (placeholder).
