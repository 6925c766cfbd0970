//! Actions from Python: range-checked, and an illegal one replaced by the agent's
//! lowest-numbered legal action.
//!
//! The replacement is the documented rule of the Python envs (PettingZoo's seed test, for one,
//! samples actions without their masks). It is the suites' own fallback: in combat the lowest
//! legal action is stop for a living unit and no-op for a dead one (SMAC's), in UAV-MEC hover;
//! GridWorld has no illegal actions.

/// Writes `actions` (`[E × N]`, any integers) into `out` as action ids, replacing each illegal
/// one (under the masks `avail`, `[E × N × n_actions]`) by the agent's lowest legal action.
/// Returns how many were replaced, or a message naming the first out-of-range action.
pub fn legal_actions(
    actions: &[i64],
    avail: &[bool],
    (n_agents, n_actions): (usize, usize),
    out: &mut [usize],
) -> Result<usize, String> {
    if let Some((k, a)) = actions.iter().enumerate().find(|(_, a)| !(0..n_actions as i64).contains(*a)) {
        let (env, agent) = (k / n_agents, k % n_agents);
        return Err(format!(
            "action {a} of agent {agent} (env {env}) is out of range: actions are 0..{n_actions}"
        ));
    }
    let mut replaced = 0;
    for ((slot, &a), mask) in out.iter_mut().zip(actions).zip(avail.chunks_exact(n_actions)) {
        let a = a as usize;
        *slot = if mask[a] {
            a
        } else {
            replaced += 1;
            mask.iter().position(|&ok| ok).unwrap_or(0)
        };
    }
    Ok(replaced)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn illegal_actions_become_the_lowest_legal_one() {
        let avail = [true, true, true, false, true, false, false, false, false];
        let mut out = [9; 3];
        assert_eq!(legal_actions(&[2, 0, 1], &avail, (3, 3), &mut out), Ok(2));
        assert_eq!(out, [2, 1, 0], "legal kept; illegal → lowest legal; no legal action → 0");
        assert_eq!(legal_actions(&[0, 1, 0], &avail, (3, 3), &mut out), Ok(1));
        assert_eq!(out, [0, 1, 0]);
    }

    #[test]
    fn out_of_range_actions_are_refused() {
        let avail = [true; 6];
        let mut out = [0; 2];
        let m = legal_actions(&[1, 3], &avail, (1, 3), &mut out).unwrap_err();
        assert!(m.contains("action 3 of agent 0 (env 1)") && m.contains("0..3"), "{m}");
        let m = legal_actions(&[-1, 0], &avail, (2, 3), &mut out).unwrap_err();
        assert!(m.contains("action -1 of agent 0 (env 0)"), "{m}");
    }
}
