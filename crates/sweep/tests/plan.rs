//! `--dry-run`'s plan: it counts cells, runs and finished runs, estimates from the timing of
//! finished runs, and runs or writes nothing.

use std::path::Path;

#[test]
fn a_dry_run_plans_without_running_and_estimates_from_finished_runs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::fs::copy(
        repo.join("scenarios/smoke.toml"),
        tmp.path().join("smoke.toml"),
    )
    .expect("copy smoke");
    let file = tmp.path().join("tiny.toml");
    std::fs::write(
        &file,
        "[sweep]\nname = \"tiny\"\nscenarios = [\"smoke\"]\npolicies = [\"mlp\", \"greedy\"]\n\
         seeds = [0, 1, 2]\n\n[set]\n\"train.epochs\" = 4\n\"train.eval_every\" = 2\n\
         \"train.warmup\" = 20\n",
    )
    .expect("sweep file");
    let s = sweep::load_sweep(&file, &[]).expect("sweep");
    let out = tmp.path().join("out");

    let before = sweep::plan(&s, &out, None, 2);
    assert_eq!(
        (before.cells.len(), before.runs(), before.remaining()),
        (2, 6, 6)
    );
    assert_eq!(before.estimate_seconds(), None);
    assert!(before.render("tiny").contains("unknown"));
    assert!(!out.exists(), "a dry run writes nothing");
    // a shard plans only its runs
    let shard: sweep::Shard = "1/2".parse().expect("shard");
    assert_eq!(sweep::plan(&s, &out, Some(shard), 2).runs(), 3);

    let mut opts = sweep::SweepOptions::new(out.clone());
    opts.jobs = 1;
    let report = sweep::run_sweep(&s, opts).expect("run");
    assert_eq!(report.finished, 6);

    let after = sweep::plan(&s, &out, None, 2);
    assert_eq!(after.remaining(), 0);
    assert!(
        after
            .cells
            .iter()
            .all(|c| c.seconds_per_run.is_some_and(|t| t > 0.0))
    );
    assert_eq!(after.estimate_seconds(), Some(0.0));
    // one run removed: the estimate is that cell's measured time, over 2 workers
    std::fs::remove_dir_all(out.join("smoke__mlp__s1")).expect("rm");
    let partial = sweep::plan(&s, &out, None, 2);
    assert_eq!(partial.remaining(), 1);
    let mlp = partial
        .cells
        .iter()
        .find(|c| c.policy == "mlp")
        .expect("mlp cell");
    let per = mlp.seconds_per_run.expect("measured");
    assert_eq!(partial.estimate_seconds(), Some(per / 2.0));
}
