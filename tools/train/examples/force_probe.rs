//! Is a tug visible in a learned policy's own states? The policy file walks the training
//! environment (the paper's commands, `--push-kind force` pushes), its 25-state windows and
//! tug labels are collected as `train policy` collects them, and then: (1) each given force
//! estimator is scored on them (MSE against answering zero), (2) a fresh CNN is trained on 90%
//! of the episodes for a few epochs and scored on the rest. Tells a co-trained estimator that
//! cannot learn from one that was not given the chance.
//!   cargo run --release -p train --example force_probe -- POLICY [ENVS] [STEPS] [EPOCHS] [ESTIMATOR...]

use std::path::Path;

use candle_core::Device;
use locomotion::policy::LearnedPolicy;
use locomotion::Controller;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use train::force_data::{rebalance, Episode, FALL_TRIM_STATES};
use train::force_train::{
    adam, evaluate, init_varmap, set_normalisation, train_epoch, ForceNet, TrainConfig,
};
use train::policy_env::{PolicyEnv, PolicyEnvConfig, PushMedium};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).expect("POLICY.safetensors");
    let envs: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(16);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3000);
    let epochs: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(8);
    let estimators = args.get(5..).unwrap_or(&[]);
    let model = RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )?;
    let bytes = std::fs::read(file)?;
    let mut cfg = PolicyEnvConfig::default();
    cfg.pushes.kind = PushMedium::Force;

    let mut episodes: Vec<Episode> = Vec::new();
    let mut falls = 0usize;
    for e in 0..envs {
        let mut seed = 500 + e as u64;
        let mut env = PolicyEnv::new(&model, cfg, seed);
        let mut policy = LearnedPolicy::from_safetensors(&bytes, model.default_pose)?;
        let mut ep = Episode::default();
        for _ in 0..steps {
            let command = env.command;
            let dt = env.physics_dt_s();
            let s = env.step_with(&mut |st| policy.step(st, &command, None, dt), |_| [0.0; 12]);
            ep.states.push(env.estimator_state());
            ep.labels.push(s.force_label);
            if s.terminated || s.truncated {
                if s.terminated {
                    falls += 1;
                    let keep = ep.states.len().saturating_sub(FALL_TRIM_STATES);
                    ep.states.truncate(keep);
                    ep.labels.truncate(keep);
                }
                episodes.push(std::mem::take(&mut ep));
                seed += 10_000;
                env = PolicyEnv::new(&model, cfg, seed);
                policy = LearnedPolicy::from_safetensors(&bytes, model.default_pose)?;
            }
        }
        episodes.push(ep);
        eprintln!("env {e}: {} episodes so far, {falls} falls", episodes.len());
    }
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let split = episodes.len() * 9 / 10;
    let (train_eps, val_eps) = episodes.split_at(split);
    let mut train_idx = rebalance(train_eps, 0.2, &mut rng);
    let val_idx = rebalance(val_eps, 0.2, &mut rng);
    let val_all = rebalance(&episodes, 0.2, &mut rng);
    println!(
        "{} episodes, {falls} falls; windows: train {} validation {} (rebalanced to 20% zeros)",
        episodes.len(),
        train_idx.len(),
        val_idx.len()
    );
    let device = Device::Cpu;
    for path in estimators {
        let mut varmap = init_varmap(0, &device)?;
        varmap.load(path)?;
        let net = ForceNet::new(&varmap)?;
        let (mse, zero) = evaluate(&net, &episodes, &val_all, &device)?;
        println!("{path}: MSE {mse:.4} against {zero:.4} answering zero (all windows)");
    }
    let varmap = init_varmap(11, &device)?;
    set_normalisation(&varmap, train_eps, &train_idx)?;
    let net = ForceNet::new(&varmap)?;
    let mut opt = adam(&varmap, 1e-3)?;
    let tc = TrainConfig {
        epochs,
        batch_size: 64,
        learning_rate: 1e-3,
        max_grad_norm: 1.0,
        seed: 5,
    };
    let (v0, zero) = evaluate(&net, val_eps, &val_idx, &device)?;
    println!("fresh CNN: epoch 0 validation {v0:.4} (answering zero {zero:.4})");
    for epoch in 1..=epochs {
        let t = train_epoch(
            &net,
            &mut opt,
            train_eps,
            &mut train_idx,
            &tc,
            &mut rng,
            |_| {},
        )?;
        let (v, _) = evaluate(&net, val_eps, &val_idx, &device)?;
        println!("fresh CNN: epoch {epoch} train {t:.4} validation {v:.4}");
    }
    Ok(())
}
