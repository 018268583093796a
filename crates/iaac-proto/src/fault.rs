//! The fault and warning bits a cycle records in every telemetry sample, and their names as the
//! supervisor (Python) spells them.

/// One cycle's fault and warning bits (the `faults` word of a telemetry sample).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FaultFlags(pub u32);

impl FaultFlags {
    /// No bit set.
    pub const NONE: Self = Self(0);
    /// This cycle's frame got no reply by the cycle's reply deadline: lost, or its reply comes
    /// late ([`FaultFlags::REPLY_LATE`] in the cycle that sees it).
    pub const FRAME_LOST: Self = Self(1 << 0);
    /// The working counter was not the expected one this cycle.
    pub const WKC_ERROR: Self = Self(1 << 1);
    /// A drive is in fault or fault reaction.
    pub const DRIVE_FAULT: Self = Self(1 << 2);
    /// A drive left operation enabled while it should be enabled.
    pub const DRIVE_DISABLED: Self = Self(1 << 3);
    /// The force sensor reports an error status.
    pub const SENSOR_STATUS: Self = Self(1 << 4);
    /// A wrench component is NaN or infinite.
    pub const SENSOR_NOT_FINITE: Self = Self(1 << 5);
    /// A wrench component is over the sensor's range.
    pub const SENSOR_RANGE: Self = Self(1 << 6);
    /// A wrench component is over its limit.
    pub const FORCE_LIMIT: Self = Self(1 << 7);
    /// The sensor has repeated the identical reading too long.
    pub const SENSOR_STUCK: Self = Self(1 << 8);
    /// The second force source's newest sample is too old.
    pub const SOURCE_STALE: Self = Self(1 << 9);
    /// A drive reports a following error.
    pub const FOLLOWING_ERROR: Self = Self(1 << 10);
    /// A joint is outside its limits.
    pub const JOINT_LIMIT: Self = Self(1 << 11);
    /// The supervisor's heartbeat is too old.
    pub const WATCHDOG: Self = Self(1 << 12);
    /// The force sensor's sample counter has not moved for too long.
    pub const SENSOR_FROZEN: Self = Self(1 << 13);
    /// Warning, not a fault: the reference was held to its speed or acceleration limit this
    /// cycle (the engine's reference limiter).
    pub const REFERENCE_LIMITED: Self = Self(1 << 14);
    /// Warning, not a fault: the desired wrench was clamped to the force limit this cycle.
    pub const FD_CLAMPED: Self = Self(1 << 15);
    /// A reply to an earlier cycle's frame arrived after that cycle's reply deadline (and was
    /// discarded) this cycle: the frame was not lost, its reply was late (a host or far-end
    /// stall). Only a network link sees it; an in-process link has no lateness.
    pub const REPLY_LATE: Self = Self(1 << 16);
    /// DC mode: this cycle's frame reached the drives after the SYNC0 edge it was meant for —
    /// they ran that edge on the previous data (a late wake-up that skipped a deadline is not
    /// this: it is counted as a missed deadline).
    pub const AFTER_SYNC0: Self = Self(1 << 17);
    /// A stop is latched.
    pub const STOPPED: Self = Self(1 << 31);

    /// The warning bits ([`FaultBit::is_warning`]): the cycle went on.
    pub const WARNINGS: Self = Self(Self::REFERENCE_LIMITED.0 | Self::FD_CLAMPED.0);

    /// The raw bits.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// Whether every bit of `other` is set.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the bits of `other`.
    pub const fn insert(&mut self, other: Self) {
        self.0 |= other.0;
    }

    /// Whether no bit is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The names of the bits set, in [`FAULT_BITS`] order (bits without a name are skipped).
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        FAULT_BITS
            .iter()
            .filter(move |b| self.contains(b.flag))
            .map(|b| b.name)
    }
}

/// One named bit of [`FaultFlags`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultBit {
    /// The flag (one bit).
    pub flag: FaultFlags,
    /// Its name in snake case, as the supervisor and the telemetry files spell it.
    pub name: &'static str,
    /// A warning (the cycle held or clamped a value and went on), not a fault.
    pub is_warning: bool,
}

impl FaultBit {
    /// The bit's position, 0 … 31.
    pub const fn bit(&self) -> u32 {
        self.flag.0.trailing_zeros()
    }
}

/// Every named bit of [`FaultFlags`], lowest first: the table handed to Python.
pub const FAULT_BITS: [FaultBit; 19] = {
    const fn b(flag: FaultFlags, name: &'static str, is_warning: bool) -> FaultBit {
        FaultBit {
            flag,
            name,
            is_warning,
        }
    }
    type F = FaultFlags;
    [
        b(F::FRAME_LOST, "frame_lost", false),
        b(F::WKC_ERROR, "wkc_error", false),
        b(F::DRIVE_FAULT, "drive_fault", false),
        b(F::DRIVE_DISABLED, "drive_disabled", false),
        b(F::SENSOR_STATUS, "sensor_status", false),
        b(F::SENSOR_NOT_FINITE, "sensor_not_finite", false),
        b(F::SENSOR_RANGE, "sensor_range", false),
        b(F::FORCE_LIMIT, "force_limit", false),
        b(F::SENSOR_STUCK, "sensor_stuck", false),
        b(F::SOURCE_STALE, "source_stale", false),
        b(F::FOLLOWING_ERROR, "following_error", false),
        b(F::JOINT_LIMIT, "joint_limit", false),
        b(F::WATCHDOG, "watchdog", false),
        b(F::SENSOR_FROZEN, "sensor_frozen", false),
        b(F::REFERENCE_LIMITED, "reference_limited", true),
        b(F::FD_CLAMPED, "fd_clamped", true),
        b(F::REPLY_LATE, "reply_late", false),
        b(F::AFTER_SYNC0, "after_sync0", false),
        b(F::STOPPED, "stopped", false),
    ]
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_bits_the_supervisor_knows() {
        // The supervisor's bit numbering, written out (the telemetry files on disk use it).
        let expected: [(u32, &str); 19] = [
            (0, "frame_lost"),
            (1, "wkc_error"),
            (2, "drive_fault"),
            (3, "drive_disabled"),
            (4, "sensor_status"),
            (5, "sensor_not_finite"),
            (6, "sensor_range"),
            (7, "force_limit"),
            (8, "sensor_stuck"),
            (9, "source_stale"),
            (10, "following_error"),
            (11, "joint_limit"),
            (12, "watchdog"),
            (13, "sensor_frozen"),
            (14, "reference_limited"),
            (15, "fd_clamped"),
            (16, "reply_late"),
            (17, "after_sync0"),
            (31, "stopped"),
        ];
        for (b, (bit, name)) in FAULT_BITS.iter().zip(expected) {
            assert_eq!((b.bit(), b.name), (bit, name));
            assert_eq!(b.flag.bits(), 1 << bit, "{name} is one bit");
            assert_eq!(b.is_warning, [14, 15].contains(&bit), "{name}");
        }
        let all = FAULT_BITS.iter().fold(0, |acc, b| {
            assert_eq!(acc & b.flag.bits(), 0, "{} twice", b.name);
            acc | b.flag.bits()
        });
        assert_eq!(all, 0x8003_FFFF);
        let warnings = FAULT_BITS
            .iter()
            .filter(|b| b.is_warning)
            .fold(0, |acc, b| acc | b.flag.bits());
        assert_eq!(FaultFlags::WARNINGS.bits(), warnings);
    }

    #[test]
    fn flags_combine_and_name_themselves() {
        let mut f = FaultFlags::NONE;
        assert!(f.is_empty());
        f.insert(FaultFlags::FORCE_LIMIT);
        f.insert(FaultFlags::STOPPED);
        assert!(f.contains(FaultFlags::FORCE_LIMIT) && !f.contains(FaultFlags::WATCHDOG));
        assert_eq!(f.bits(), 0x8000_0080);
        assert_eq!(f.names().collect::<Vec<_>>(), ["force_limit", "stopped"]);
        assert_eq!(FaultFlags(1 << 20).names().count(), 0, "an unnamed bit");
    }
}
