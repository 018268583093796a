//! Float64 accuracy of the two realizations of the law against an extended-precision
//! (double-double) evaluation of the same law: k = 0 (a double pole at z = 1), the paper's
//! section-4 set m = 1, b = 300, ki = 20, T = 1 ms, seeded white noise in [−1, 1) N.
//!
//! Prints max |ex − ref| / max |ref| at 4 s, 30 s, 300 s and 3600 s.
//! Run: `cargo run --release -p iaac-core --example accuracy`.

#[path = "../src/admittance/reference.rs"]
#[allow(dead_code)]
mod reference;

use iaac_core::AxisLaw;
use iaac_core::admittance::{AxisParams, Cascade, DirectForm};
use reference::{CascadeRef, DirectRef, RelErr, WhiteNoise};

fn main() -> Result<(), iaac_core::Error> {
    let (m, b, k, ki, dt) = (1.0, 300.0, 0.0, 20.0, 1e-3);
    let p = AxisParams::new(m, b, k, ki)?;
    let mut direct = DirectForm::new(p, dt)?;
    let mut cascade = Cascade::new(p, dt)?;
    let mut reference = DirectRef::new(m, b, k, ki, dt);
    let mut cross = CascadeRef::new(m, b, k, ki, dt);
    let mut noise = WhiteNoise::new(0x1AAC);
    let (mut e_direct, mut e_cascade, mut e_refs) =
        (RelErr::default(), RelErr::default(), RelErr::default());
    let checkpoints = [4.0, 30.0, 300.0, 3600.0];
    println!(
        "m = {m}, b = {b}, k = {k}, ki = {ki}, T = {dt} s, white noise in [-1, 1) N, seed 0x1AAC"
    );
    println!("max |ex - ref| / max |ref|, ref = eq. (14) in double-double");
    println!(
        "{:>8} {:>14} {:>14} {:>22}",
        "t [s]", "direct (14)", "cascade", "ref: cascade vs (14)"
    );
    let mut n = 0u64;
    for &t_end in &checkpoints {
        let n_end = (t_end / dt).round() as u64;
        while n < n_end {
            let ef = noise.sample();
            let r = reference.step(ef);
            e_direct.add(direct.step(ef), r);
            e_cascade.add(cascade.step(ef), r);
            e_refs.add_wide(cross.step(ef), r);
            n += 1;
        }
        println!(
            "{t_end:>8} {:>14.3e} {:>14.3e} {:>22.3e}",
            e_direct.get(),
            e_cascade.get(),
            e_refs.get()
        );
    }
    Ok(())
}
