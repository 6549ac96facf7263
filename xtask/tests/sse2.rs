//! Bit-identity of the fused multiply-add kernels across instruction sets, for real: the
//! trainer's `train` example built for the x86-64 baseline (SSE2, no FMA instruction:
//! `RUSTFLAGS="-C target-cpu=x86-64"`, its own target folder `target/sse2`) trains on `smoke`
//! and must write the same `metrics.csv` and `eval.csv`, byte for byte, as this build
//! (x86-64-v3, `vfmadd` instructions) running the same runs in-process on two threads — for the
//! quantum policy in f64 and f32 and for the MLP. The baseline binary's qsim and qpolicy code is
//! disassembled (`objdump`) to show it holds no FMA instruction, so the two builds really differ.
//!
//! Slow (a second build of the trainer and its dependencies, ≈ 2–3 minutes on 2 cores): runs when
//! `CI=true` or `QMDRL_SSE2_TEST=1`, otherwise returns after saying so. Needs `cargo` and
//! `objdump` (binutils); without them it fails when `CI=true`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn wanted() -> bool {
    testkit::slow_tests_enabled("QMDRL_SSE2_TEST")
}

/// Builds the baseline `train` example and returns its path.
fn build_baseline() -> PathBuf {
    let target = repo().join("target/sse2");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(repo())
        .args([
            "build",
            "--release",
            "-p",
            "drone-run",
            "--example",
            "train",
        ])
        .env("RUSTFLAGS", "-C target-cpu=x86-64")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env("CARGO_TARGET_DIR", &target)
        .status()
        .expect("cargo runs");
    assert!(
        status.success(),
        "baseline build of the train example failed"
    );
    target.join("release/examples/train")
}

/// FMA instructions inside functions of the workspace's numeric crates, per the disassembly.
fn fma_instructions(binary: &Path) -> usize {
    let out = Command::new("objdump")
        .args(["-d", "-C", "--no-show-raw-insn"])
        .arg(binary)
        .output()
        .expect("objdump (binutils) runs");
    assert!(out.status.success(), "objdump failed");
    let text = String::from_utf8_lossy(&out.stdout);
    let mut in_ours = false;
    let mut count = 0;
    for line in text.lines() {
        if line.ends_with(">:") {
            in_ours = ["<qsim::", "<qpolicy::", "<mdrl::"]
                .iter()
                .any(|p| line.contains(p));
            continue;
        }
        if in_ours
            && line
                .split_whitespace()
                .nth(1)
                .is_some_and(|op| op.starts_with("vfmadd") || op.starts_with("vfnmadd"))
        {
            count += 1;
        }
    }
    count
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_baseline_sse2_build_trains_to_the_same_bytes() {
    if !wanted() {
        eprintln!("SKIPPED: slow; set QMDRL_SSE2_TEST=1 (CI=true runs it)");
        return;
    }
    let baseline = build_baseline();
    assert_eq!(
        fma_instructions(&baseline),
        0,
        "the baseline build holds FMA instructions: RUSTFLAGS did not take effect"
    );
    let scenario = repo().join("scenarios/smoke.toml");
    let tmp = tempfile::tempdir().expect("tmp");
    for (policy, sets) in [
        ("quantum", &["train.epochs=60"][..]),
        (
            "quantum",
            &["train.epochs=60", "policy.quantum.precision=\"f32\""],
        ),
        ("mlp", &["train.epochs=60"]),
    ] {
        let tag = format!("{policy}-{}", sets.len());
        let (a, b) = (
            tmp.path().join(format!("{tag}-sse2")),
            tmp.path().join(&tag),
        );
        let status = Command::new(&baseline)
            .arg(&scenario)
            .args([policy, "0"])
            .arg(&a)
            .args(sets)
            .stdout(std::process::Stdio::null())
            .status()
            .expect("baseline train runs");
        assert!(status.success(), "{tag}: baseline run failed");
        let overrides: Vec<drone_run::Override> = sets
            .iter()
            .map(|s| drone_run::Override::parse_cli(s).expect("override"))
            .collect();
        let cfg = drone_run::RunConfig::load(&scenario, &overrides).expect("smoke");
        let kind: drone_run::PolicyKind = policy.parse().expect("policy");
        let opts = trainer::RunOptions {
            threads: Some(2),
            ..Default::default()
        };
        drone_run::run_training(&cfg, kind, 0, &b, opts, &mut []).expect("native run");
        for f in ["metrics.csv", "eval.csv"] {
            assert!(
                read(&a.join(f)) == read(&b.join(f)),
                "{tag}: {f} differs between the SSE2 and the x86-64-v3 build"
            );
        }
        eprintln!("sse2 test: {tag}: metrics.csv and eval.csv identical");
    }
}
