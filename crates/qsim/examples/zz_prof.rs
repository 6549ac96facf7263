use qsim::{Angle, Circuit, SimulatorIn, Real};
fn run<T: Real>() {
    let (q, d, b) = (5usize, 20usize, 32usize);
    let mut c = Circuit::new(q).unwrap();
    let mut p = 0;
    for r in 0..d.div_ceil(q) {
        for k in 0..q { c.ry(k, Angle::input(r * q + k, std::f64::consts::PI)).unwrap(); }
        for k in 0..q { c.u3(k, Angle::Param(p), Angle::Param(p+1), Angle::Param(p+2)).unwrap(); p += 3; }
        for k in 0..q { c.cu3(k, (k+1)%q, Angle::Param(p), Angle::Param(p+1), Angle::Param(p+2)).unwrap(); p += 3; }
    }
    let mut sim = SimulatorIn::<T>::new(&c, b).unwrap();
    let params: Vec<f64> = (0..c.n_params()).map(|i| 0.1 + 0.013 * i as f64).collect();
    let x: Vec<f64> = (0..b * d).map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0).collect();
    let dz = vec![0.25; b * q];
    let mut z = vec![0.0; b * q];
    let mut gp = vec![0.0; c.n_params()];
    let mut gi = vec![0.0; b * d];
    let t = std::time::Instant::now();
    let mut n = 0;
    while t.elapsed().as_secs_f64() < 3.0 {
        for _ in 0..100 {
            sim.forward(&params, &x, b, &mut z).unwrap();
            sim.backward(&dz, &mut gp, Some(&mut gi)).unwrap();
        }
        n += 100;
    }
    println!("{} {:.3} us/sample", T::NAME, t.elapsed().as_secs_f64() * 1e6 / (n * b) as f64);
}
fn main() {
    if std::env::args().nth(1).as_deref() == Some("f32") { run::<f32>() } else { run::<f64>() }
}
