//! Bidirectional RRT-Connect (Kuffner and LaValle 2000) over [`Validity`].

use std::time::Instant;

use super::rng::Rng;
use super::validity::Validity;
use crate::error::Result;

/// One tree: nodes (flat, `nq` each) and each node's parent (the root's is itself).
struct Tree {
    nq: usize,
    q: Vec<f64>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: &[f64]) -> Self {
        Tree { nq: root.len(), q: root.to_vec(), parent: vec![0] }
    }

    fn len(&self) -> usize {
        self.parent.len()
    }

    fn node(&self, i: usize) -> &[f64] {
        &self.q[i * self.nq..(i + 1) * self.nq]
    }

    fn push(&mut self, q: &[f64], parent: usize) -> usize {
        self.q.extend_from_slice(q);
        self.parent.push(parent);
        self.parent.len() - 1
    }

    /// The node nearest to `q` (Euclidean): a linear scan, as cheap as one distance
    /// evaluation for the few thousand nodes a plan grows.
    fn nearest(&self, q: &[f64]) -> usize {
        let d2 = |i: usize| self.node(i).iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
        (0..self.len()).fold((0, f64::INFINITY), |(best, bd), i| {
            let d = d2(i);
            if d < bd {
                (i, d)
            } else {
                (best, bd)
            }
        })
        .0
    }

    /// The configurations from node `i` up to the root.
    fn branch(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = vec![self.node(i).to_vec()];
        while self.parent[i] != i {
            i = self.parent[i];
            out.push(self.node(i).to_vec());
        }
        out
    }
}

enum Extend {
    /// The new node is the target itself.
    Reached(usize),
    /// A new node one step towards the target.
    Advanced(usize),
    Trapped,
}

/// One step of `tree` towards `target`: at most `step` (rad) from the nearest node,
/// kept if the node and the edge to it are valid.
fn extend(tree: &mut Tree, target: &[f64], step: f64, validity: &mut Validity<'_>, scratch: &mut [f64]) -> Result<Extend> {
    let near = tree.nearest(target);
    let from = tree.node(near);
    let d = from.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    let reached = d <= step;
    let f = if reached { 1.0 } else { step / d };
    for ((s, a), b) in scratch.iter_mut().zip(from).zip(target) {
        *s = a + f * (b - a);
    }
    if reached {
        scratch.copy_from_slice(target);
    }
    if !validity.point(scratch)? || !validity.edge(tree.node(near), scratch)? {
        return Ok(Extend::Trapped);
    }
    let i = tree.push(scratch, near);
    Ok(if reached { Extend::Reached(i) } else { Extend::Advanced(i) })
}

/// What a search found.
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    /// The path from start to goal, both included, or `None` when the budget ran out.
    pub path: Option<Vec<Vec<f64>>>,
    /// Samples drawn.
    pub samples: usize,
    /// Nodes in both trees at the end.
    pub nodes: usize,
}

/// Bidirectional RRT-Connect from `start` to `goal`, both valid under `validity`:
/// the trees take turns extending one step towards a uniform sample of the sampling
/// box, and the other then connects (extends repeatedly) towards the new node.
///
/// # Arguments
/// * `step` - longest extension (rad, Euclidean).
/// * `max_samples`, `deadline` - the search stops at whichever comes first.
///
/// # Returns
/// The path (every edge valid), or `None` in [`Search::path`]; an error only for
/// malformed input.
pub fn rrt_connect(
    start: &[f64],
    goal: &[f64],
    validity: &mut Validity<'_>,
    step: f64,
    max_samples: usize,
    deadline: Instant,
    rng: &mut Rng,
) -> Result<Search> {
    let nq = validity.nq();
    let (lower, upper) = validity.bounds();
    let (lower, upper) = (lower.to_vec(), upper.to_vec());
    let mut trees = [Tree::new(start), Tree::new(goal)];
    // trees[a] grows towards the sample; a == 1 means the goal tree is growing.
    let mut a = 0;
    let (mut sample, mut scratch) = (vec![0.0; nq], vec![0.0; nq]);
    let mut samples = 0;
    while samples < max_samples && Instant::now() < deadline {
        samples += 1;
        for ((s, lo), hi) in sample.iter_mut().zip(&lower).zip(&upper) {
            *s = rng.range(*lo, *hi);
        }
        let [grow, other] = if a == 0 { [0, 1] } else { [1, 0] };
        let new = match extend(&mut trees[grow], &sample, step, validity, &mut scratch)? {
            Extend::Trapped => None,
            Extend::Reached(i) | Extend::Advanced(i) => Some(i),
        };
        if let Some(new) = new {
            let target = trees[grow].node(new).to_vec();
            loop {
                if Instant::now() >= deadline {
                    break;
                }
                match extend(&mut trees[other], &target, step, validity, &mut scratch)? {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(j) => {
                        let (mut from_grow, from_other) = (trees[grow].branch(new), trees[other].branch(j));
                        from_grow.reverse();
                        // The meeting node is in both branches: keep one copy.
                        from_grow.extend(from_other.into_iter().skip(1));
                        if grow == 1 {
                            from_grow.reverse();
                        }
                        let nodes = trees[0].len() + trees[1].len();
                        return Ok(Search { path: Some(from_grow), samples, nodes });
                    }
                }
            }
        }
        a = 1 - a;
    }
    Ok(Search { path: None, samples, nodes: trees[0].len() + trees[1].len() })
}
