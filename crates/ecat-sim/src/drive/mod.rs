//! The joint drive: a CiA 402 servo drive in cyclic synchronous position mode, one per joint.
//!
//! - [`params`]: the joint's mechanics and the drive's settings;
//! - [`model`]: the drive itself — power state machine, CSP interpolation, position and velocity
//!   loops, motor, reducer, encoder, faults — independent of any object dictionary;
//! - [`dictionary`]: what the MainDevice sees of it — the object dictionary, the PDO mapping and
//!   the SII image;
//! - [`application`]: the two joined behind the ESC ([`Drive`]).

mod application;
mod dictionary;
mod model;
mod params;

pub use application::Drive;
pub(crate) use dictionary::drive_sii_image;
pub use dictionary::{DRIVE_NAME, drive_sii};
pub use model::Cia402Drive;
pub use params::{
    COUNTS_PER_REV, COUNTS_PER_REV_RANGE, DriveSettings, JointParams, check_counts_per_rev,
};

#[cfg(test)]
mod tests;
