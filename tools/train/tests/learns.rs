//! The training machinery learns a problem whose answer is known: labels that are a fixed
//! function of the window (the lateral acceleration over the last steps, and a joint's
//! offset, both exact, the other inputs noise), so a working network and optimiser must
//! bring the loss far below answering zero.

use candle_core::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use train::force_data::Episode;
use train::force_train::{adam, evaluate, init_varmap, train_epoch, ForceNet, TrainConfig};

fn synthetic(seed: u64, steps: usize) -> Episode {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ep = Episode::default();
    let mut push = 0.0f32;
    for t in 0..steps {
        if t % 40 == 0 {
            push = if rng.random_bool(0.5) {
                rng.random_range(-0.75..0.75)
            } else {
                0.0
            };
        }
        let mut s = [0.0f32; 42];
        for v in s.iter_mut() {
            *v = rng.random_range(-0.5..0.5);
        }
        // The push shows in the lateral acceleration and in a hip's offset.
        s[4] = 2.0 * push;
        s[6] = push;
        ep.states.push(s);
        ep.labels.push([0.0, push, 0.0]);
    }
    ep
}

#[test]
fn the_network_learns_a_learnable_signal() {
    let device = Device::Cpu;
    let episodes: Vec<Episode> = (0..4).map(|k| synthetic(k, 1000)).collect();
    let mut index: Vec<(usize, usize)> = episodes
        .iter()
        .enumerate()
        .flat_map(|(e, ep)| ep.window_ends().map(move |t| (e, t)))
        .collect();
    let val: Vec<(usize, usize)> = index.split_off(index.len() * 3 / 4);
    let varmap = init_varmap(3, &device).unwrap();
    let net = ForceNet::new(&varmap).unwrap();
    let cfg = TrainConfig {
        epochs: 10,
        batch_size: 64,
        learning_rate: 1e-3,
        max_grad_norm: 1.0,
        seed: 3,
    };
    let mut opt = adam(&varmap, cfg.learning_rate).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (before, zero) = evaluate(&net, &episodes, &val, &device).unwrap();
    for _ in 0..cfg.epochs {
        train_epoch(
            &net,
            &mut opt,
            &episodes,
            &mut index,
            &cfg,
            &mut rng,
            |_| {},
        )
        .unwrap();
    }
    let (after, _) = evaluate(&net, &episodes, &val, &device).unwrap();
    assert!(
        after < 0.5 * zero,
        "validation loss {before:.4} -> {after:.4}, answering zero {zero:.4}"
    );
}
