//! A step allocates nothing on the heap: a counting global allocator watches 2,000 vectorised
//! steps (with auto-resets) of every registered preset.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env, registry};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the thread under test counts (the test harness allocates on its own threads).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

// SAFETY: forwards every call to the system allocator unchanged, only counting allocations.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    for name in registry::names() {
        let envs = (0..4).map(|_| make_env(&name).unwrap()).collect();
        let mut venv = VecEnv::new(envs, 3, 1);
        let spec = venv.spec().clone();
        let mut rng = env_rng(3, 9);
        let mut actions = vec![0; 4 * spec.n_agents];
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let mut episodes = 0;
        // SMAClite's combat maps beyond the paper's three are up to 40 times slower a step:
        // they run until an episode can have ended by the step limit.
        let paper = ["2m_vs_1z/", "3m/", "8m/"].iter().any(|m| name.starts_with(m));
        let steps =
            if evagen_envs::combat::handles(&name) && !paper { spec.episode_limit + 1 } else { 2_000 };
        COUNTING.with(|c| c.set(true));
        for _ in 0..steps {
            random_legal_actions(venv.avail(), spec.n_actions, &mut rng, &mut actions);
            episodes += venv.step(&actions).len();
        }
        COUNTING.with(|c| c.set(false));
        let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(allocated, 0, "{name}: {allocated} heap allocations in {steps} steps");
        assert!(episodes > 0, "{name}: the loop must cover auto-resets");
    }
}
