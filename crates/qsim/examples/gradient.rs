//! Gradients three ways on a small encoder + trainable circuit, for a batch of two samples:
//! adjoint (the default), parameter shift and finite difference agree.
//! `cargo run --release -p qsim --example gradient`

use qsim::{Angle, Circuit, GradMethod, QsimError, Simulator};
use qsim::{Batch, Simulate, Vjp};
use std::f64::consts::PI;

fn main() -> Result<(), QsimError> {
    let mut c = Circuit::new(2)?;
    c.ry(0, Angle::input(0, PI))?.ry(1, Angle::input(1, PI))?;
    c.u3(0, Angle::Param(0), Angle::Param(1), Angle::Param(2))?;
    c.cu3(0, 1, Angle::Param(3), Angle::Param(4), Angle::Param(5))?;
    let params = [0.3, -0.7, 1.1, 0.9, 0.2, -0.4];
    let inputs = [0.1, 0.5, -0.3, 0.8]; // two samples × two inputs
    let d_expval = [1.0, 0.0, 0.0, 1.0]; // L = <Z0> of sample 0 + <Z1> of sample 1
    let mut sim = Simulator::new(&c, 2)?;
    for m in [
        GradMethod::Adjoint,
        GradMethod::ParameterShift,
        GradMethod::FiniteDifference { step: 1e-4 },
    ] {
        let mut z = [0.0; 4];
        let mut gp = [0.0; 6];
        let mut gi = [0.0; 4];
        sim.vjp(
            m,
            Batch::new(&params, &inputs, 2),
            Vjp {
                d_expval: &d_expval,
                expval: &mut z,
                grad_params: &mut gp,
                grad_inputs: Some(&mut gi),
            },
        )?;
        println!("{m:?}\n  dL/dθ = {gp:+.9?}\n  dL/dx = {gi:+.9?}");
    }
    Ok(())
}
