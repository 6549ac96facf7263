//! The exact router: among every way of inserting SWAPs between the gates of a circuit on a
//! layout (the gates kept in circuit order, each two-qubit gate on coupled positions when it
//! runs), and every initial placement of the logical qubits, the one of least expected error
//! (`Σ −ln(1 − e)` over the native gates, the score [`crate::route`] ranks layouts by).
//!
//! A shortest path (Dijkstra) over the states `(gates done, placement)`: from each state, run
//! the next gate at the placement (a two-qubit gate only where the placement couples its
//! qubits), run it and SWAP its qubits merged into it (where its kind allows,
//! [`crate::native`]; a SWAP before a gate on the same pair is this with the gate's qubits
//! exchanged), or SWAP the qubits of one edge of the layout. With `n` qubits and `m` gates there
//! are `(m + 1)·n!` states (8 520 for the Q-policy's 5 qubits and 70 gates), so this runs for
//! `n ≤ 6`. Dijkstra pops states in
//! increasing cost, so a search stops as soon as its cheapest open state costs more than the
//! best layout found so far: a layout that cannot win is abandoned early.

use std::cmp::{Ordering, Reverse};
use std::collections::{BinaryHeap, HashMap};

use qsim::Op;

use crate::native::merges_swap;
use crate::route::{OpCosts, Placed, exchanged, permutations};

/// Where the logical qubits may start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Start {
    /// Anywhere on the layout (the search also chooses the placement).
    Free,
    /// Logical qubit `k` on position `k`.
    Identity,
}

/// A route: the placed ops (SWAPs included) and each logical qubit's final position.
pub(crate) struct Route {
    pub placed: Vec<Placed>,
    pub measure: Vec<usize>,
}

/// Why no route is returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NoRoute {
    /// Every route costs at least the bound.
    Bound,
    /// The layout's coupling cannot bring some gate's qubits together.
    Unreachable,
}

/// A transition of the search.
#[derive(Debug, Clone, Copy)]
enum Step {
    /// The next gate at the state's placement.
    Gate,
    /// The next gate, then a SWAP of its positions merged into it.
    GateSwap,
    /// SWAP positions (in the cheaper orientation).
    Swap(usize, usize),
}

/// A heap entry: cost, then state index (so equal costs pop in a fixed order).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key(f64, usize);

impl Eq for Key {}

impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Key {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

/// Placements (`pos_of[logical] = position`) and, per placement and layout edge, the
/// placement after swapping the edge's positions.
struct Placements {
    all: Vec<Vec<usize>>,
    swapped: Vec<Vec<usize>>,
}

fn placements(n: usize, edges: &[(usize, usize)]) -> Placements {
    let all = permutations(n);
    let index: HashMap<&[usize], usize> = all
        .iter()
        .enumerate()
        .map(|(i, p)| (p.as_slice(), i))
        .collect();
    let swapped = all
        .iter()
        .map(|pos_of| {
            edges
                .iter()
                .map(|&(x, y)| {
                    let next: Vec<usize> = pos_of.iter().map(|&p| exchanged(p, x, y)).collect();
                    index[next.as_slice()]
                })
                .collect()
        })
        .collect();
    Placements { all, swapped }
}

/// The cheapest route of `ops` on a layout with position adjacency `adj` (module docs), or
/// why there is none: every route costs `≥ bound`, or some gate cannot be routed.
pub(crate) fn route_exact(
    ops: &[Op],
    adj: &[Vec<bool>],
    start: Start,
    bound: f64,
    costs: &mut OpCosts<'_>,
) -> Result<Route, NoRoute> {
    let n = adj.len();
    let edges: Vec<(usize, usize)> = (0..n)
        .flat_map(|x| (x + 1..n).map(move |y| (x, y)))
        .filter(|&(x, y)| adj[x][y])
        .collect();
    let swaps: Vec<(f64, usize, usize)> = edges
        .iter()
        .map(|&(x, y)| {
            let (a, b) = (costs.of(&Placed::Swap(x, y)), costs.of(&Placed::Swap(y, x)));
            if b < a { (b, y, x) } else { (a, x, y) }
        })
        .collect();
    let pl = placements(n, &edges);
    // edge_of[x][y] (x < y): the index of edge (x, y) in `edges`
    let mut edge_of = vec![vec![usize::MAX; n]; n];
    for (e, &(x, y)) in edges.iter().enumerate() {
        edge_of[x][y] = e;
    }
    let p_count = pl.all.len();
    let end = ops.len() * p_count; // the first state with every gate done
    let states = end + p_count;
    let mut dist = vec![f64::INFINITY; states];
    let mut pred: Vec<Option<(usize, Step)>> = vec![None; states];
    let mut done = vec![false; states];
    let mut heap = BinaryHeap::new();
    let sources = match start {
        Start::Free => 0..p_count,
        Start::Identity => 0..1, // permutations() starts with the identity
    };
    for s in sources {
        dist[s] = 0.0;
        heap.push(Reverse(Key(0.0, s)));
    }
    let relax = |heap: &mut BinaryHeap<Reverse<Key>>,
                 dist: &mut [f64],
                 pred: &mut [Option<(usize, Step)>],
                 (from, to, c, step): (usize, usize, f64, Step)| {
        if c < dist[to] {
            dist[to] = c;
            pred[to] = Some((from, step));
            heap.push(Reverse(Key(c, to)));
        }
    };
    while let Some(Reverse(Key(c, s))) = heap.pop() {
        if done[s] {
            continue;
        }
        done[s] = true;
        if c >= bound {
            return Err(NoRoute::Bound);
        }
        let (i, p) = (s / p_count, s % p_count);
        if i == ops.len() {
            return Ok(unwind(ops, &pl, &pred, s));
        }
        let w = ops[i].wires();
        let pos_of = &pl.all[p];
        let at = match w[..] {
            [a] => Some([pos_of[a], 0]),
            [a, b] => adj[pos_of[a]][pos_of[b]].then_some([pos_of[a], pos_of[b]]),
            _ => None,
        };
        if let Some(at) = at {
            let gate = costs.of(&Placed::Op(i, at));
            let next = s + p_count;
            relax(
                &mut heap,
                &mut dist,
                &mut pred,
                (s, next, c + gate, Step::Gate),
            );
            if w.len() == 2 && merges_swap(ops[i].kind()) {
                let merged = costs.of(&Placed::OpSwap(i, at));
                let e = edge_of[at[0].min(at[1])][at[0].max(at[1])];
                let next = (i + 1) * p_count + pl.swapped[p][e];
                relax(
                    &mut heap,
                    &mut dist,
                    &mut pred,
                    (s, next, c + merged, Step::GateSwap),
                );
            }
        }
        for (e, &(cost, x, y)) in swaps.iter().enumerate() {
            let next = i * p_count + pl.swapped[p][e];
            relax(
                &mut heap,
                &mut dist,
                &mut pred,
                (s, next, c + cost, Step::Swap(x, y)),
            );
        }
    }
    Err(NoRoute::Unreachable)
}

/// The placed ops of the path that ends at `last`.
fn unwind(ops: &[Op], pl: &Placements, pred: &[Option<(usize, Step)>], last: usize) -> Route {
    let mut chain = Vec::new();
    let mut s = last;
    while let Some((from, step)) = pred[s] {
        chain.push((from, step));
        s = from;
    }
    chain.reverse();
    let p_count = pl.all.len();
    let placed = chain
        .into_iter()
        .map(|(from, step)| match step {
            Step::Gate | Step::GateSwap => {
                let (i, pos_of) = (from / p_count, &pl.all[from % p_count]);
                let w = ops[i].wires();
                let second = w.get(1).map_or(0, |&b| pos_of[b]);
                let at = [pos_of[w[0]], second];
                match step {
                    Step::GateSwap => Placed::OpSwap(i, at),
                    _ => Placed::Op(i, at),
                }
            }
            Step::Swap(x, y) => Placed::Swap(x, y),
        })
        .collect();
    Route {
        placed,
        measure: pl.all[last % p_count].clone(),
    }
}
