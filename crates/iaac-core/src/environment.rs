//! Placeholder: filled in by its own change before anything lands.
