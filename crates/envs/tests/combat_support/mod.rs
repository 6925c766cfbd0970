//! Shared driver of the combat integration tests: an env with its own view buffers.

use evagen_envs::combat::{CombatConfig, CombatEnv, MapInfo};
use evagen_envs::env::random_legal_actions;
use evagen_envs::{EnvRng, MultiAgentEnv, StepOutcome, Views};

/// One combat env and the buffers it writes.
pub struct Runner {
    pub env: CombatEnv,
    pub obs: Vec<f32>,
    pub state: Vec<f32>,
    pub avail: Vec<bool>,
    pub actions: Vec<usize>,
}

#[allow(dead_code)] // Each test file uses its own subset.
impl Runner {
    pub fn new(config: CombatConfig) -> Self {
        let name = config.map.name.clone();
        let env = CombatEnv::new(&name, config).expect("valid config");
        let s = env.spec().clone();
        Runner {
            env,
            obs: vec![f32::NAN; s.n_agents * s.obs_dim],
            state: vec![f32::NAN; s.state_dim],
            avail: vec![false; s.n_agents * s.n_actions],
            actions: vec![0; s.n_agents],
        }
    }

    /// The preset `preset` of built-in map `map`.
    pub fn preset(map: &str, preset: &str) -> Self {
        Runner::new(
            CombatConfig::preset(MapInfo::built_in(map).expect("built-in map"), preset).expect("preset"),
        )
    }

    pub fn n_actions(&self) -> usize {
        self.env.spec().n_actions
    }

    pub fn obs_of(&self, agent: usize) -> &[f32] {
        let d = self.env.spec().obs_dim;
        &self.obs[agent * d..(agent + 1) * d]
    }

    pub fn reset(&mut self, seed: u64) {
        self.env.reset(seed, Views { obs: &mut self.obs, state: &mut self.state, avail: &mut self.avail });
    }

    /// Steps with `self.actions`, checking first that each is legal.
    pub fn step(&mut self) -> StepOutcome {
        let na = self.n_actions();
        for (i, &a) in self.actions.iter().enumerate() {
            assert!(self.avail[i * na + a], "agent {i}: illegal action {a}");
        }
        self.env
            .step(&self.actions, Views { obs: &mut self.obs, state: &mut self.state, avail: &mut self.avail })
    }

    pub fn scripted(&mut self, rng: &mut EnvRng) {
        self.env.scripted_actions(rng, &mut self.actions);
    }

    pub fn random(&mut self, rng: &mut EnvRng) {
        let na = self.n_actions();
        random_legal_actions(&self.avail, na, rng, &mut self.actions);
    }
}
