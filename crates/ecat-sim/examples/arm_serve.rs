//! Serves the arm's bus — seven CiA 402 drives and the F/T sensor over the paper's pose, a level
//! surface 1 mm under the probe — on a raw Ethernet interface for `SECONDS` seconds, so any
//! MainDevice (SOEM, TwinCAT, ethercrab) can be pointed at it.
//!
//! `cargo run -p ecat-sim --example arm_serve -- IFACE [SECONDS]`

use std::time::Duration;

use ecat_sim::link::{self, StopFlag};
use ecat_sim::{
    ArmModel, Bus, EscConfig, FtParams, Plane, RealClock, Scene, SubDevice, World, arm_devices,
    paper_arm,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let iface = args.next().ok_or("usage: arm_serve IFACE [SECONDS]")?;
    let seconds: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(60);
    let mut q0 = [0.0; 7];
    for (q, d) in q0.iter_mut().zip(iaac_core::kinematics::PAPER_POSE_DEG) {
        *q = d.to_radians();
    }
    let arm = paper_arm(0.05)?;
    let tip = arm.tcp(&q0).translation.vector;
    let scene = Scene::new(
        Box::new(arm),
        Box::new(Plane::level(tip.z - 0.001)?),
        27_000.0,
    )?;
    let devices: Vec<SubDevice> = arm_devices(q0, FtParams::default())?
        .into_iter()
        .map(|d| SubDevice::new(EscConfig::new(d.sii()), Box::new(d)))
        .collect();
    let mut bus = Bus::new(devices, World::new(scene, q0), Box::new(RealClock::new()));
    let stop = StopFlag::new();
    let s = stop.clone();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(seconds));
        s.stop();
    });
    let sock = link::raw::bind(&iface)?;
    eprintln!("arm_serve: 8 SubDevices on interface {iface} for {seconds} s");
    let stats = link::raw::serve::<std::io::Sink>(&mut bus, &sock, &stop, None)?;
    eprintln!(
        "arm_serve: {} frames received, {} replied",
        stats.received, stats.replied
    );
    Ok(())
}
