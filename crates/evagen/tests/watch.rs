//! `Trainer::watch` (what `evagen render --run` draws) plays exactly the first evaluation
//! episode: the same seed and, greedily, the same actions as `evaluate`'s episode 0, for an MLP,
//! a GRU and EVA-Gen's beliefs.

mod common;

use evagen::Trainer;

#[test]
fn watching_replays_the_first_evaluation_episode() {
    for (algo, extra) in [
        ("mappo", &[][..]),
        ("mappo", &["network.gru=true", "network.chunk_len=10"][..]),
        ("eva-gen", &["eva.aux_batch=128"][..]),
    ] {
        let config = common::small_config(algo, 3, 640, extra);
        let mut trainer = Trainer::new(config, common::corridor(false)).expect("trainer");
        trainer.iterate().expect("an iteration");
        let first = trainer.evaluate(1).expect("eval");
        let mut frames = 0;
        let watched = trainer.watch(|_| frames += 1).expect("watch");
        assert_eq!(
            watched.length as usize + 1,
            frames,
            "{algo} {extra:?}: a frame after reset and each step"
        );
        assert_eq!(
            (watched.episode_return, watched.length as f32, f32::from(u8::from(watched.success))),
            (first.mean_return, first.mean_length, first.success_rate),
            "{algo} {extra:?}"
        );
        let mut again = 0;
        assert_eq!(trainer.watch(|_| again += 1).expect("watch"), watched, "{algo} {extra:?}: reproducible");
    }
}
