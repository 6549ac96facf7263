//! A Bell state: H on qubit 0, then CNOT(0 → 1), gives (|00⟩ + |11⟩)/√2.
//! `cargo run --release -p qsim --example bell_state`

use qsim::{Batch, Simulate};
use qsim::{Circuit, QsimError, Simulator};

fn main() -> Result<(), QsimError> {
    let mut c = Circuit::new(2)?;
    c.h(0)?.cnot(0, 1)?;
    let mut sim = Simulator::new(&c, 1)?;
    let mut z = [0.0; 2];
    sim.forward(Batch::new(&[], &[], 1), &mut z)?;
    let s = sim.state(0)?;
    // Index = 2·q0 + q1 (qubit 0 is the most significant bit).
    for (i, (re, im)) in s.re.iter().zip(&s.im).enumerate() {
        println!("|{:02b}⟩: {re:+.6} {im:+.6}i", i);
    }
    println!("<Z0> = {:+.6}, <Z1> = {:+.6}", z[0], z[1]);
    Ok(())
}
