//! The simulated world shared by all SubDevices of the bus: the arm the seven drives move, the
//! surface its tool touches, and the contact wrench the F/T sensor reads.
//!
//! The interface is narrow on purpose: joint positions in ([`World::set_joint`], called by the
//! drives), contact wrench out ([`World::sensor_wrench`] for the sensor, [`World::joint_torque`]
//! for the drives). The arm and the surface are models behind two traits, so the kinematics and
//! the surface profiles of iaac-core plug in without the emulator knowing their internals.
//!
//! # Contact
//! World frame = the arm's base frame, z up. The tool tip (the arm's TCP) touches the surface
//! `z = h(x, y)` when it is below it: with penetration `d = h(x, y) − z_tip > 0` and the unit
//! surface normal `n` (pointing up, out of the surface), the surface pushes the tool with
//! `F = ke · d · n_z · n` (the penetration measured along the normal). The contact is unilateral
//! (docs/design.md §2.7): no penetration, no force — the surface never pulls.
//!
//! # The sensor frame
//! The F/T sensor sits at the flange and its frame is the flange frame. It reads the wrench the
//! environment applies to the tool, moved to the flange origin and expressed in the flange frame:
//! `f_s = Rᵀ F`, `t_s = Rᵀ ((p_tip − p_flange) × F)`. With the flange z axis pointing at the
//! surface (the paper's pose), pressing reads negative along the sensor z, as in the paper's
//! experiments (docs/design.md §2.6). The joints feel `τ = Jᵀ [F; 0]` (J the TCP Jacobian).
//!
//! The world holds no random state: given the same joint sequence it gives the same wrenches, so
//! the whole bus is deterministic under the sensor's noise seed.

use iaac_core::Vector6;
use iaac_core::environment::{Contact, Spring};
use iaac_core::kinematics::{JointLimits, Joints, SrsArm, SrsGeometry};
use iaac_core::profile::Profile;
use nalgebra::{Isometry3, SMatrix, Translation3, Vector3};

use crate::error::{AppError, positive};

/// Geometric Jacobian of the TCP in the base frame, rows (vx, vy, vz, ωx, ωy, ωz).
pub type Jacobian = SMatrix<f64, 6, 7>;

/// The kinematics of the arm, as the world needs them.
pub trait ArmModel: std::fmt::Debug + Send {
    /// The flange pose (the sensor frame) in the base frame.
    fn flange(&self, q: &[f64; 7]) -> Isometry3<f64>;
    /// The TCP (tool tip) pose in the base frame.
    fn tcp(&self, q: &[f64; 7]) -> Isometry3<f64>;
    /// The geometric Jacobian of the TCP, written into `jac`.
    fn jacobian_mut(&self, q: &[f64; 7], jac: &mut Jacobian);
}

/// The iaac arm: iaac-core's 7-DOF SRS kinematics (geometry and frames documented there; the
/// flange frame is the sensor frame, the TCP the tool tip).
impl ArmModel for SrsArm {
    fn flange(&self, q: &[f64; 7]) -> Isometry3<f64> {
        SrsArm::flange(self, &Joints::from_column_slice(q))
    }

    fn tcp(&self, q: &[f64; 7]) -> Isometry3<f64> {
        SrsArm::forward(self, &Joints::from_column_slice(q))
    }

    fn jacobian_mut(&self, q: &[f64; 7], jac: &mut Jacobian) {
        SrsArm::jacobian_mut(self, &Joints::from_column_slice(q), jac);
    }
}

/// The paper's arm (iaac-core's default SRS geometry, 800 mm reach, default joint limits) with a
/// straight probe of `tool_length` m along the flange z axis.
pub fn paper_arm(tool_length: f64) -> Result<SrsArm, AppError> {
    crate::error::non_negative("tool_length", tool_length)?;
    let geometry = SrsGeometry::default().with_tool(Isometry3::from_parts(
        Translation3::new(0.0, 0.0, tool_length),
        nalgebra::UnitQuaternion::identity(),
    ))?;
    Ok(SrsArm::new(geometry, JointLimits::default()))
}

/// A surface under the tool, as height over the base x-y plane.
pub trait SurfaceModel: std::fmt::Debug + Send {
    /// Height of the surface at (x, y), m.
    fn height(&self, x: f64, y: f64) -> f64;
    /// Gradient (∂h/∂x, ∂h/∂y) at (x, y).
    fn gradient(&self, x: f64, y: f64) -> (f64, f64);
}

/// A plane `h(x, y) = z0 + sx·x + sy·y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Height at the base axis, m.
    pub z0: f64,
    /// Slope along x.
    pub sx: f64,
    /// Slope along y.
    pub sy: f64,
}

impl Plane {
    /// A plane; refuses non-finite values.
    pub fn new(z0: f64, sx: f64, sy: f64) -> Result<Self, AppError> {
        crate::error::finite("z0", z0)?;
        crate::error::finite("sx", sx)?;
        crate::error::finite("sy", sy)?;
        Ok(Plane { z0, sx, sy })
    }

    /// A level plane at height `z0`.
    pub fn level(z0: f64) -> Result<Self, AppError> {
        Self::new(z0, 0.0, 0.0)
    }
}

impl SurfaceModel for Plane {
    fn height(&self, x: f64, y: f64) -> f64 {
        self.z0 + self.sx * x + self.sy * y
    }

    fn gradient(&self, _x: f64, _y: f64) -> (f64, f64) {
        (self.sx, self.sy)
    }
}

/// A surface whose height follows an iaac-core [`Profile`] along one horizontal direction:
/// `h(x, y) = profile(s)` with `s = ((x, y) − origin) · direction` the distance along it in
/// metres (the profile's time axis read as distance). The paper's section 4 surface — flat, then
/// a sinusoid — crossed at constant speed v is `profile(t)` with t = s / v.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileSurface {
    profile: Profile,
    origin: (f64, f64),
    direction: (f64, f64),
}

impl ProfileSurface {
    /// The step of the central difference that gives the slope, m.
    const DS: f64 = 1e-6;

    /// A profile surface; `direction` is normalised and must not be zero.
    pub fn new(
        profile: Profile,
        origin: (f64, f64),
        direction: (f64, f64),
    ) -> Result<Self, AppError> {
        for v in [origin.0, origin.1, direction.0, direction.1] {
            crate::error::finite("origin/direction", v)?;
        }
        let n = direction.0.hypot(direction.1);
        positive("|direction|", n)?;
        Ok(ProfileSurface {
            profile,
            origin,
            direction: (direction.0 / n, direction.1 / n),
        })
    }

    fn s(&self, x: f64, y: f64) -> f64 {
        (x - self.origin.0) * self.direction.0 + (y - self.origin.1) * self.direction.1
    }
}

impl SurfaceModel for ProfileSurface {
    fn height(&self, x: f64, y: f64) -> f64 {
        self.profile.eval(self.s(x, y))
    }

    fn gradient(&self, x: f64, y: f64) -> (f64, f64) {
        let s = self.s(x, y);
        let d =
            (self.profile.eval(s + Self::DS) - self.profile.eval(s - Self::DS)) / (2.0 * Self::DS);
        (d * self.direction.0, d * self.direction.1)
    }
}

/// The arm, the surface and the contact spring.
#[derive(Debug)]
pub struct Scene {
    arm: Box<dyn ArmModel>,
    surface: Box<dyn SurfaceModel>,
    spring: Spring,
    /// Where the tip's x is below `.0`, this spring instead (a surface whose stiffness changes
    /// along the way).
    step: Option<(f64, Spring)>,
}

impl Scene {
    /// A scene with contact stiffness `ke` N/m (> 0): iaac-core's unilateral spring.
    pub fn new(
        arm: Box<dyn ArmModel>,
        surface: Box<dyn SurfaceModel>,
        ke: f64,
    ) -> Result<Self, AppError> {
        positive("ke", ke)?;
        let spring = Spring::new(ke, Contact::Unilateral)?;
        Ok(Scene {
            arm,
            surface,
            spring,
            step: None,
        })
    }

    /// The same scene with stiffness `ke` N/m (> 0) where the tip's base-frame x is below `x`.
    pub fn with_stiffness_below_x(self, x: f64, ke: f64) -> Result<Self, AppError> {
        positive("ke", ke)?;
        Ok(Scene {
            step: Some((x, Spring::new(ke, Contact::Unilateral)?)),
            ..self
        })
    }

    /// The contact stiffness, N/m.
    pub fn ke(&self) -> f64 {
        self.spring.ke()
    }
}

/// The simulated world shared by all SubDevices of the bus.
#[derive(Debug, Default)]
pub struct World {
    joints: [f64; 7],
    scene: Option<Scene>,
    dirty: bool,
    sensor_wrench: Vector6,
    contact_force: Vector3<f64>,
    penetration: f64,
    joint_torques: [f64; 7],
    jac: Jacobian,
}

impl World {
    /// A world with a scene and the arm at `q0`.
    pub fn new(scene: Scene, q0: [f64; 7]) -> Self {
        let mut w = World {
            joints: q0,
            scene: Some(scene),
            dirty: true,
            ..World::default()
        };
        w.update();
        w
    }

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
            && *slot != q
        {
            *slot = q;
            self.dirty = true;
        }
    }

    /// Recomputes the contact for the present joints (done lazily by the readers).
    pub fn update(&mut self) {
        if !self.dirty {
            return;
        }
        self.dirty = false;
        let Some(scene) = &self.scene else {
            return;
        };
        let tcp = scene.arm.tcp(&self.joints);
        let flange = scene.arm.flange(&self.joints);
        let tip = tcp.translation.vector;
        let h = scene.surface.height(tip.x, tip.y);
        let d = h - tip.z;
        let (gx, gy) = scene.surface.gradient(tip.x, tip.y);
        let n = Vector3::new(-gx, -gy, 1.0).normalize();
        // The unilateral spring gives ke·max(0, h − z): no force unless the tip is inside. The
        // penetration along the normal is d·n_z, and the push is along the normal.
        let spring = match &scene.step {
            Some((x, s)) if tip.x < *x => s,
            _ => &scene.spring,
        };
        let push = spring.force(h, tip.z);
        let f = if push.is_finite() && n.iter().all(|c| c.is_finite()) {
            n * (push * n.z)
        } else {
            Vector3::zeros()
        };
        self.penetration = d.max(0.0);
        self.contact_force = f;
        let r_t = flange.rotation.to_rotation_matrix().transpose();
        let arm = tip - flange.translation.vector;
        let fs = r_t * f;
        let ts = r_t * arm.cross(&f);
        self.sensor_wrench = Vector6::new(fs.x, fs.y, fs.z, ts.x, ts.y, ts.z);
        scene.arm.jacobian_mut(&self.joints, &mut self.jac);
        let w = Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
        let tau = self.jac.transpose() * w;
        for (i, t) in tau.iter().enumerate() {
            self.joint_torques[i] = *t;
        }
    }

    /// The torque the contact applies at joint `j`'s output, N·m, for the joints as last
    /// updated.
    pub fn joint_torque(&self, j: usize) -> f64 {
        self.joint_torques.get(j).copied().unwrap_or(0.0)
    }

    /// The wrench the F/T sensor feels, in its own frame [Fx Fy Fz Tx Ty Tz].
    pub fn sensor_wrench(&mut self) -> Vector6 {
        self.update();
        self.sensor_wrench
    }

    /// The force the surface applies to the tool, base frame, N.
    pub fn contact_force(&mut self) -> Vector3<f64> {
        self.update();
        self.contact_force
    }

    /// How deep the tool tip is in the surface, m (0 out of contact).
    pub fn penetration(&mut self) -> f64 {
        self.update();
        self.penetration
    }

    /// The TCP pose, if the world has an arm.
    pub fn tcp(&self) -> Option<Isometry3<f64>> {
        self.scene.as_ref().map(|s| s.arm.tcp(&self.joints))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A Cartesian test arm: joints 0..3 are the flange x, y, z; the flange points down
    /// (rotated π about x) and the tool reaches `tool` below it.
    #[derive(Debug)]
    pub struct Gantry {
        pub tool: f64,
    }

    impl ArmModel for Gantry {
        fn flange(&self, q: &[f64; 7]) -> Isometry3<f64> {
            Isometry3::from_parts(
                Translation3::new(q[0], q[1], q[2]),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            )
        }
        fn tcp(&self, q: &[f64; 7]) -> Isometry3<f64> {
            self.flange(q) * Translation3::new(0.0, 0.0, self.tool)
        }
        fn jacobian_mut(&self, _q: &[f64; 7], jac: &mut Jacobian) {
            jac.fill(0.0);
            for i in 0..3 {
                jac[(i, i)] = 1.0;
            }
        }
    }

    fn world(surface: Plane, z: f64) -> World {
        let scene =
            Scene::new(Box::new(Gantry { tool: 0.1 }), Box::new(surface), 27_000.0).unwrap();
        World::new(scene, [0.2, 0.0, z, 0.0, 0.0, 0.0, 0.0])
    }

    #[test]
    fn pressing_reads_negative_along_sensor_z() {
        // Tool tip at z = 0.4 − 0.1 = 0.3; surface at 0.301: 1 mm in.
        let mut w = world(Plane::level(0.301).unwrap(), 0.4);
        let s = w.sensor_wrench();
        assert!((s[2] + 27.0).abs() < 1e-9, "{s}");
        assert!(s[0].abs() < 1e-12 && s[1].abs() < 1e-12);
        assert!(
            s.fixed_rows::<3>(3).norm() < 1e-12,
            "a force along the tool axis has no moment"
        );
        assert!(
            (w.contact_force().z - 27.0).abs() < 1e-9,
            "the surface pushes up"
        );
        assert!((w.penetration() - 0.001).abs() < 1e-12);
        // The gantry's z joint feels the push up.
        assert!((w.joint_torque(2) - 27.0).abs() < 1e-9);
    }

    #[test]
    fn contact_is_unilateral() {
        let mut w = world(Plane::level(0.29).unwrap(), 0.4);
        assert_eq!(w.sensor_wrench(), Vector6::zeros());
        assert_eq!(w.joint_torque(2), 0.0);
        // Moving down into it, then out again.
        w.set_joint(2, 0.38);
        assert!(w.sensor_wrench()[2] < 0.0);
        w.set_joint(2, 0.5);
        assert_eq!(w.sensor_wrench(), Vector6::zeros(), "never pulls");
    }

    #[test]
    fn sloped_surface_gives_lateral_force_and_moment_in_the_sensor_frame() {
        // h = 0.29 + 0.1 x = 0.31 under the tip (x = 0.2): 10 mm in; the normal tilts to −x.
        let mut w = world(Plane::new(0.29, 0.1, 0.0).unwrap(), 0.4);
        let s = w.sensor_wrench();
        let f = w.contact_force();
        assert!(f.x < 0.0 && f.z > 0.0);
        assert!((f.x / f.z + 0.1).abs() < 1e-12, "force along the normal");
        // Flange rotated π about x: sensor x = base x, sensor z = −base z.
        assert!((s[0] - f.x).abs() < 1e-9 && (s[2] + f.z).abs() < 1e-9);
        // Moment about the flange of a force at the tip 0.1 m down: r × F, r = (0, 0, −0.1) base.
        let m = Vector3::new(0.0, 0.0, -0.1).cross(&f);
        assert!(
            (s[4] - (-m.y)).abs() < 1e-9,
            "sensor y = −base y: {s} vs {m}"
        );
        assert!(Plane::new(f64::NAN, 0.0, 0.0).is_err());
        assert!(
            Scene::new(
                Box::new(Gantry { tool: 0.1 }),
                Box::new(Plane::level(0.0).unwrap()),
                0.0
            )
            .is_err()
        );
    }

    fn paper_pose() -> [f64; 7] {
        let mut q = [0.0; 7];
        for (i, d) in iaac_core::kinematics::PAPER_POSE_DEG.iter().enumerate() {
            q[i] = d.to_radians();
        }
        q
    }

    #[test]
    fn the_paper_arm_pressing_down_reads_negative_sensor_z() {
        let arm = paper_arm(0.05).unwrap();
        let q = paper_pose();
        let tip = ArmModel::tcp(&arm, &q).translation.vector;
        // The kinematics put the flange 0.06 m up, pointing down: the probe tip is 0.01 m up.
        assert!((tip.z - 0.01).abs() < 1e-9, "{tip}");
        let scene = Scene::new(
            Box::new(arm),
            Box::new(Plane::level(tip.z + 0.001).unwrap()),
            27_000.0,
        )
        .unwrap();
        let mut w = World::new(scene, q);
        let s = w.sensor_wrench();
        assert!((s[2] + 27.0).abs() < 1e-6, "{s}");
        assert!(s[0].abs() < 1e-6 && s[1].abs() < 1e-6 && s.fixed_rows::<3>(3).norm() < 1e-6);
        // Joint 2 (index 1) carries the push at the tip's lever from the shoulder axis.
        let lever = tip.x;
        assert!(
            (w.joint_torque(1).abs() - 27.0 * lever).abs() < 1e-6,
            "{} vs {}",
            w.joint_torque(1),
            27.0 * lever
        );
        assert!(paper_arm(-0.1).is_err());
    }

    #[test]
    fn a_profile_surface_follows_the_profile_along_its_direction() {
        // A sinusoidal bump of 2 mm amplitude and 0.1 m wavelength along +x from x = 0.
        let p = Profile::sinusoid(0.3, 0.002, 10.0, 0.0).unwrap();
        let surf = ProfileSurface::new(p, (0.0, 0.0), (2.0, 0.0)).unwrap();
        assert!(
            (surf.height(0.025, 5.0) - 0.302).abs() < 1e-12,
            "crest a quarter wave in; y does not matter"
        );
        let (gx, gy) = surf.gradient(0.0, 0.0);
        // dh/dx = A·2π·f = 0.002·2π·10 at the zero crossing.
        assert!((gx - 0.002 * std::f64::consts::TAU * 10.0).abs() < 1e-6 && gy == 0.0);
        assert!(
            ProfileSurface::new(Profile::constant(0.0).unwrap(), (0.0, 0.0), (0.0, 0.0)).is_err()
        );
        // In the world: the tip 1 mm under the crest feels ke·1 mm straight up.
        let scene = Scene::new(Box::new(Gantry { tool: 0.1 }), Box::new(surf), 27_000.0).unwrap();
        assert_eq!(scene.ke(), 27_000.0);
        let mut w = World::new(scene, [0.025, 0.0, 0.401, 0.0, 0.0, 0.0, 0.0]);
        let f = w.contact_force();
        assert!((f.z - 27.0).abs() < 1e-6 && f.x.abs() < 1e-4, "{f}");
    }

    #[test]
    fn a_world_without_a_scene_feels_nothing() {
        let mut w = World::default();
        w.set_joint(1, 0.5);
        w.set_joint(9, 1.0);
        w.set_joint(2, f64::NAN);
        assert_eq!(w.joints(), &[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(w.sensor_wrench(), Vector6::zeros());
        assert!(w.tcp().is_none());
    }
}
