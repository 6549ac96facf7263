//! Finite-shot readout: the exact ⟨Z⟩ next to seeded estimates from 100 and 10 000 shots.
//! `cargo run --release -p qsim --example shots`

use qsim::{Angle, Circuit, QsimError, Simulator};
use qsim::{Batch, Simulate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), QsimError> {
    let mut c = Circuit::new(3)?;
    c.rx(0, Angle::Const(1.0))?
        .ry(1, Angle::Const(2.0))?
        .cnot(0, 2)?;
    let mut sim = Simulator::new(&c, 1)?;
    let mut exact = [0.0; 3];
    sim.forward(Batch::new(&[], &[], 1), &mut exact)?;
    println!("exact       {exact:+.4?}");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for shots in [100, 10_000] {
        let mut est = [0.0; 3];
        sim.sample_expval_z(shots, &mut rng, &mut est)?;
        println!("{shots:>6} shots {est:+.4?}");
    }
    Ok(())
}
