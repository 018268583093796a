//! Tests of the admittance module.
use super::reference::*;

#[test]
fn scratch_refs() {
    for (m, b, k, ki) in [(1.0, 300.0, 0.0, 20.0), (1.0, 300.0, 1000.0, 20.0), (1.0, 300.0, 0.0, 0.0), (1.0, 300.0, 1000.0, 0.0)] {
        let mut d = DirectRef::new(m, b, k, ki, 1e-3);
        let mut c = CascadeRef::new(m, b, k, ki, 1e-3);
        let mut w = WhiteNoise::new(1);
        let mut e = RelErr::default();
        for _ in 0..4000 {
            let ef = w.sample();
            e.add_wide(c.step(ef), d.step(ef));
        }
        println!("{m} {b} {k} {ki}: {:e}", e.get());
    }
}
