//! The joint drive: a CiA 402 servo drive in cyclic synchronous position mode.

mod model;

pub use model::{
    COUNTS_PER_REV, COUNTS_PER_REV_RANGE, Cia402Drive, DriveSettings, JointParams,
    check_counts_per_rev,
};
