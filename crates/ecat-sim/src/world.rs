//! Placeholder: the simulated arm and its contact with the surface, filled in by its own change.

/// The simulated world shared by all SubDevices of the bus.
#[derive(Debug, Default)]
pub struct World {}
