//! The simulated world shared by all SubDevices of the bus: the seven joint positions the drives
//! set, and the contact wrench the F/T sensor reads.

use iaac_core::Vector6;

/// The simulated world shared by all SubDevices of the bus.
#[derive(Debug, Default)]
pub struct World {
    joints: [f64; 7],
    joint_torques: [f64; 7],
    sensor_wrench: Vector6,
}

impl World {
    /// Joint `j`'s position, rad (0 for an index past 6).
    pub fn joint(&self, j: usize) -> f64 {
        self.joints.get(j).copied().unwrap_or(0.0)
    }

    /// All seven joint positions, rad.
    pub fn joints(&self) -> &[f64; 7] {
        &self.joints
    }

    /// Sets joint `j`'s position (a drive moved it); ignored past index 6 or when not finite.
    pub fn set_joint(&mut self, j: usize, q: f64) {
        if let Some(slot) = self.joints.get_mut(j)
            && q.is_finite()
        {
            *slot = q;
        }
    }

    /// The torque the contact applies at joint `j`'s output, N·m.
    pub fn joint_torque(&self, j: usize) -> f64 {
        self.joint_torques.get(j).copied().unwrap_or(0.0)
    }

    /// The wrench the F/T sensor feels, in its own frame [Fx Fy Fz Tx Ty Tz].
    pub fn sensor_wrench(&mut self) -> Vector6 {
        self.sensor_wrench
    }
}
