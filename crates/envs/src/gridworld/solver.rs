//! A privileged scripted solver for every task under the `hold` regime (so also `latch` and
//! `open`): agents take turns holding switches so that every door on the way is open.
//!
//! Plans (docs/specs.md §1.2–1.4):
//! - Pass: agent 0 holds the left switch until agent 1 holds the right one, then crosses.
//! - SecretRoom: agent 0 holds the main switch s0 until agent 1 holds s1 in room 1, then enters.
//! - MultiRoom: A holds s0 (door0) until B holds s1 in room 1 (door2); C enters room 3 and holds
//!   s3 (door1); A enters room 2 and holds s2 (doors 3, 4) for good; then B and C walk into room 2.

use std::collections::VecDeque;

use super::{CELLS, Cell, GridWorld, Task, idx, moved};

/// What one agent is doing this step.
#[derive(Debug, Clone, Copy)]
enum Goal {
    /// Stay within radius of switch `k`.
    Hold(usize),
    /// Walk to a cell.
    Reach(Cell),
}

/// Writes the solver's action for every agent.
pub(super) fn act(env: &GridWorld, actions: &mut [usize]) {
    let holding =
        |agent: usize, switch: usize| env.tables.switch_cover[idx(env.pos[agent])] & (1 << switch) != 0;
    for (agent, action) in actions.iter_mut().enumerate() {
        let goal = match (env.layout().task, agent) {
            (Task::Pass, 0) => {
                if holding(1, 0) {
                    Goal::Reach((14, 17))
                } else {
                    Goal::Hold(1)
                }
            }
            (Task::Pass, _) => Goal::Hold(0),
            (Task::SecretRoom, 0) => {
                if holding(1, 1) {
                    Goal::Reach((5, 18))
                } else {
                    Goal::Hold(0)
                }
            }
            (Task::SecretRoom, _) => Goal::Hold(1),
            (Task::MultiRoom, 0) => {
                if holding(1, 1) || env.layout().in_target(env.pos[0]) {
                    Goal::Hold(2)
                } else {
                    Goal::Hold(0)
                }
            }
            (Task::MultiRoom, 1) => {
                if holding(0, 2) {
                    Goal::Reach((12, 22))
                } else {
                    Goal::Hold(1)
                }
            }
            (Task::MultiRoom, _) => {
                if holding(0, 2) {
                    Goal::Reach((18, 22))
                } else {
                    Goal::Hold(3)
                }
            }
        };
        *action = step_towards(env, env.pos[agent], goal);
    }
}

/// The action that pursues `goal` from `at`.
fn step_towards(env: &GridWorld, at: Cell, goal: Goal) -> usize {
    match goal {
        Goal::Hold(k) => {
            let switch = env.layout().switches[k];
            if at == switch {
                // Step to a free neighbour: still within radius 1, so the switch stays on.
                (0..4).find(|&a| moved(at, a).is_some_and(|c| env.passable(c))).unwrap_or(0)
            } else {
                step_to_cell(env, at, switch)
            }
        }
        Goal::Reach(cell) => step_to_cell(env, at, cell),
    }
}

/// First move of a shortest path from `at` to `target`, with closed doors counted as passable
/// (a move into a closed door is blocked, which makes the agent wait at it).
fn step_to_cell(env: &GridWorld, at: Cell, target: Cell) -> usize {
    let walls = &env.layout().walls;
    let mut dist = vec![usize::MAX; CELLS];
    let mut queue = VecDeque::from([target]);
    dist[idx(target)] = 0;
    while let Some(c) = queue.pop_front() {
        for a in 0..4 {
            if let Some(n) = moved(c, a).filter(|&n| !walls[idx(n)] && dist[idx(n)] == usize::MAX) {
                dist[idx(n)] = dist[idx(c)] + 1;
                queue.push_back(n);
            }
        }
    }
    (0..4)
        .filter_map(|a| moved(at, a).map(|c| (a, dist[idx(c)])))
        .min_by_key(|&(_, d)| d)
        .map_or(0, |(a, _)| a)
}
