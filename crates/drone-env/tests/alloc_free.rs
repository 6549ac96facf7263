//! `step_into` and `actions_into` allocate nothing once their buffers have grown: counted with
//! a global allocator wrapper (the only test in this binary, so no other thread allocates
//! while it counts).
#![allow(unsafe_code)] // a counting GlobalAlloc needs `unsafe impl`; it only forwards to System

use drone_env::{Controller, DroneEnv, GreedyReplan, RandomController, Scenario, Step};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
}

/// Steps `env` to the end of the episode with `ctrl`, through the reusing calls; returns the
/// number of allocations made.
fn allocations_of_episode(env: &mut DroneEnv, ctrl: &mut dyn Controller) -> usize {
    let (mut actions, mut step) = (Vec::new(), Step::default());
    // first step grows the buffers
    ctrl.actions_into(env, &mut actions);
    ok(env.step_into(&actions, &mut step));
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    while !env.is_truncated() {
        ctrl.actions_into(env, &mut actions);
        ok(env.step_into(&actions, &mut step));
    }
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn steps_allocate_nothing_after_the_first() {
    // walking users, a failure mid-episode, re-planning: every branch of a step is exercised
    let mut sc = Scenario::malfunction();
    sc.users.speed = 1.5;
    let mut env = ok(DroneEnv::new(sc, 3));
    let mut replan = GreedyReplan::new();
    replan.reset(&env);
    assert!(!env.failure_schedule().is_empty());
    assert_eq!(allocations_of_episode(&mut env, &mut replan), 0);
    assert_eq!(env.alive().iter().filter(|a| !**a).count(), 1);

    env.reset(None);
    let mut random = RandomController::new(1);
    assert_eq!(allocations_of_episode(&mut env, &mut random), 0);

    // the counter does count: the allocating `step` allocates
    env.reset(None);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let step = ok(env.step(&[0; 4]));
    assert!(ALLOCATIONS.load(Ordering::Relaxed) > before);
    assert_eq!(step.rewards.len(), 4);
}
