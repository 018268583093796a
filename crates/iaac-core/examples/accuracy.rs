//! Float64 accuracy of the two realizations of the law against an extended-precision
//! (double-double) evaluation of the same law: k = 0 (a double pole at z = 1), the paper's
//! section-4 set m = 1, b = 300, ki = 20, T = 1 ms, seeded white noise in [−1, 1) N.
//!
//! Prints max |ex − ref| / max |ref| at 4 s, 30 s, 300 s and 3600 s, measured by
//! [`iaac_core::accuracy::drift`].
//! Run: `cargo run --release -p iaac-core --example accuracy`.

use iaac_core::accuracy::drift;
use iaac_core::admittance::AxisParams;

fn main() -> Result<(), iaac_core::Error> {
    let (m, b, k, ki, dt) = (1.0, 300.0, 0.0, 20.0, 1e-3);
    let seed = 0x1AAC;
    let checkpoints = [4.0, 30.0, 300.0, 3600.0];
    println!(
        "m = {m}, b = {b}, k = {k}, ki = {ki}, T = {dt} s, white noise in [-1, 1) N, seed 0x1AAC"
    );
    println!("max |ex - ref| / max |ref|, ref = eq. (14) in double-double");
    println!(
        "{:>8} {:>14} {:>14} {:>22}",
        "t [s]", "direct (14)", "cascade", "ref: cascade vs (14)"
    );
    let d = drift(
        AxisParams::new(m, b, k, ki)?,
        dt,
        &checkpoints,
        seed,
        1.0,
        None,
    )?;
    for (i, t_end) in d.t.iter().enumerate() {
        println!(
            "{t_end:>8} {:>14.3e} {:>14.3e} {:>22.3e}",
            d.direct[i], d.cascade[i], d.reference_cross[i]
        );
    }
    Ok(())
}
