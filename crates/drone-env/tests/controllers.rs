//! The scripted controllers' rules, checked on the default layout.

use drone_env::{
    Controller, DroneEnv, FailureEvent, Greedy, GreedyReplan, RandomController, Scenario,
};

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
}

/// The default scenario with drone `drone` failing at step 1.
fn failing(drone: usize) -> DroneEnv {
    let mut sc = Scenario::default();
    sc.malfunction.events = vec![FailureEvent { drone, step: 1 }];
    ok(DroneEnv::new(sc, 0))
}

#[test]
fn greedy_assigns_nearest_pairs_first() {
    let env = ok(DroneEnv::new(Scenario::default(), 0));
    let mut g = Greedy::new();
    g.reset(&env);
    let targets: Vec<usize> = g
        .targets()
        .iter()
        .map(|t| t.unwrap_or(usize::MAX))
        .collect();
    // a permutation: every drone holds one of the 4 hotspots
    let mut sorted = targets.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, vec![0, 1, 2, 3]);
    // the first pair taken is the globally nearest (drone, centre) pair
    let (d, h) = env
        .drone_positions()
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            env.hotspots()
                .iter()
                .enumerate()
                .map(move |(k, h)| (i, k, p.distance(h.centre)))
        })
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(i, k, _)| (i, k))
        .unwrap_or_default();
    assert_eq!(targets[d], h);
}

#[test]
fn greedy_moves_along_the_larger_offset_and_then_hovers() {
    let mut env = ok(DroneEnv::new(Scenario::default(), 0));
    let mut g = Greedy::new();
    g.reset(&env);
    for _ in 0..40 {
        let before = env.drone_positions().to_vec();
        let actions = g.actions(&env);
        for (i, a) in actions.iter().enumerate() {
            let k = g.targets()[i].unwrap_or_default();
            let off = env.hotspots()[k].centre - before[i];
            let expected = if off.x.abs().max(off.y.abs()) <= 4.0 {
                0
            } else if off.x.abs() >= off.y.abs() {
                if off.x >= 0.0 { 3 } else { 4 }
            } else if off.y >= 0.0 {
                1
            } else {
                2
            };
            assert_eq!(*a, expected, "drone {i}, offset {off}");
        }
        ok(env.step(&actions));
    }
    // after 40 steps every drone hovers within v/2 = 4 m (per axis) of its centre
    for (i, p) in env.drone_positions().iter().enumerate() {
        let c = env.hotspots()[g.targets()[i].unwrap_or_default()].centre;
        assert!(
            (c - *p).abs().max_element() <= 4.0,
            "drone {i} at {p}, centre {c}"
        );
    }
}

#[test]
fn replan_moves_the_smallest_holder_to_a_larger_freed_hotspot() {
    let probe = ok(DroneEnv::new(Scenario::default(), 0));
    let mut g = Greedy::new();
    g.reset(&probe);
    let plan: Vec<usize> = g.targets().iter().map(|t| t.unwrap_or_default()).collect();
    let users: Vec<usize> = probe.hotspots().iter().map(|h| h.users).collect();
    assert_eq!(users, vec![12, 8, 6, 6]);
    for failed in 0..4 {
        let mut env = failing(failed);
        let (mut keep, mut replan) = (Greedy::new(), GreedyReplan::new());
        keep.reset(&env);
        replan.reset(&env);
        let a = replan.actions(&env);
        ok(env.step(&a));
        keep.actions(&env);
        replan.actions(&env);
        let freed = plan[failed];
        assert_eq!(replan.targets()[failed], None);
        let held_min = (0..4)
            .filter(|&i| i != failed)
            .map(|i| users[plan[i]])
            .min()
            .unwrap_or(0);
        // who should move: the holder of a smallest-held hotspot nearest to the freed centre
        let c = env.hotspots()[freed].centre;
        let mover = (0..4)
            .filter(|&i| i != failed && users[plan[i]] == held_min)
            .min_by(|&i, &j| {
                env.drone_positions()[i]
                    .distance(c)
                    .total_cmp(&env.drone_positions()[j].distance(c))
            });
        for i in (0..4).filter(|&i| i != failed) {
            // the plain greedy never changes its plan
            assert_eq!(keep.targets()[i], Some(plan[i]));
            let expected = if users[freed] > held_min && Some(i) == mover {
                freed
            } else {
                plan[i]
            };
            assert_eq!(
                replan.targets()[i],
                Some(expected),
                "failed {failed}, drone {i}"
            );
        }
    }
}

#[test]
fn random_controller_is_seeded_and_uniform() {
    let env = ok(DroneEnv::new(Scenario::default(), 0));
    let (mut a, mut b) = (RandomController::new(3), RandomController::new(3));
    let mut counts = [0usize; 5];
    for _ in 0..2000 {
        let x = a.actions(&env);
        assert_eq!(x, b.actions(&env));
        for v in x {
            counts[v] += 1;
        }
    }
    // 8000 draws, expected 1600 per action; 5 σ = 5·√(8000·0.2·0.8) ≈ 179
    for c in counts {
        assert!((1421..=1779).contains(&c), "{counts:?}");
    }
    // a failed drone draws nothing and hovers
    let mut env = failing(2);
    ok(env.step(&[0; 4]));
    assert!((0..50).all(|_| a.actions(&env)[2] == 0));
}
