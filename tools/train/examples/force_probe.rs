//! Is a tug visible in a learned policy's own states? The policy file walks the training
//! environment (the paper's commands, `--push-kind force` pushes), its 25-state windows and
//! tug labels are collected as `train policy` collects them, and then: (1) each given force
//! estimator is scored on them (MSE against answering zero), (2) a fresh CNN is trained on 90%
//! of the episodes for a few epochs and scored on the rest, and first (0) the state values
//! that follow the tug most closely: each value's correlation with the label's x and y, the
//! state taken 0, 5 and 10 policy steps after the label (within an episode). Tells a
//! co-trained estimator that cannot learn from one that was not given the chance, and a tug
//! the state does not show from one it shows late.
//!   cargo run --release -p train --example force_probe -- POLICY [--envs 16] [--steps 3000]
//!       [--epochs 8] [--estimator FILE]... [--command TABLE.toml] [--action-std 0]
//! The policy drives the environment as `train policy` does (its actor on the observation with
//! its velocity estimate, force input zero), plus Gaussian noise of `--action-std` on each
//! action (the rollouts' exploration; 0: its mean action, as at run time).

use std::path::{Path, PathBuf};

use candle_core::Device;
use clap::Parser;
use locomotion::policy::LearnedPolicy;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use train::force_data::{rebalance, Episode, FALL_TRIM_STATES};
use train::force_train::{
    adam, evaluate, init_varmap, set_normalisation, train_epoch, ForceNet, TrainConfig,
};
use train::policy_env::{PolicyEnv, PolicyEnvConfig, PushMedium};
use train::policy_train::normal;

#[derive(Parser)]
struct Args {
    /// The policy file (actor and velocity estimator).
    policy: PathBuf,
    #[arg(long, default_value_t = 16)]
    envs: usize,
    /// Policy steps per environment.
    #[arg(long, default_value_t = 3000)]
    steps: usize,
    /// The fresh CNN's epochs (0: none).
    #[arg(long, default_value_t = 8)]
    epochs: usize,
    /// Force estimators to score on the windows.
    #[arg(long)]
    estimator: Vec<PathBuf>,
    /// A `[command]` table to draw from instead of the paper's (a policy walked outside the
    /// ranges it was trained on mostly falls).
    #[arg(long)]
    command: Option<PathBuf>,
    /// Noise on each action (std, action units), as in the training rollouts.
    #[arg(long, default_value_t = 0.0)]
    action_std: f32,
    /// Start the "fresh" CNN from this estimator's weights and standardisation instead (does
    /// a co-trained estimator still learn from good windows?).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Zero the output layer first, as `train policy` starts its co-trained estimator.
    #[arg(long)]
    zero_head: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let (envs, steps, epochs) = (args.envs, args.steps, args.epochs);
    let model = RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )?;
    let bytes = std::fs::read(&args.policy)?;
    let mut cfg = PolicyEnvConfig::default();
    cfg.pushes.kind = PushMedium::Force;
    if let Some(table) = &args.command {
        cfg.command = stack_config::load(table)?;
    }

    let policy = LearnedPolicy::from_safetensors(&bytes, model.default_pose)?;
    let mut episodes: Vec<Episode> = Vec::new();
    let mut falls = 0usize;
    for e in 0..envs {
        let mut seed = 500 + e as u64;
        let mut env = PolicyEnv::new(&model, cfg, seed);
        let mut noise = ChaCha8Rng::seed_from_u64(900 + e as u64);
        let mut ep = Episode::default();
        for _ in 0..steps {
            let v = policy.velocity_estimator.forward(&env.estimator_state());
            let obs = env.observation([v[0], v[1], v[2]], [0.0; 3]);
            let mean = policy.actor.forward(&obs);
            let action: [f32; 12] =
                core::array::from_fn(|k| mean[k] + args.action_std * normal(&mut noise) as f32);
            let s = env.step(&action);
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
            }
        }
        episodes.push(ep);
        eprintln!("env {e}: {} episodes so far, {falls} falls", episodes.len());
    }
    for lag in [0usize, 5, 10] {
        for (axis, name) in [(0, "x"), (1, "y")] {
            let mut r: Vec<(f64, usize)> = (0..neural_net::observation::STATE_LEN)
                .map(|j| (correlation(&episodes, lag, axis, j), j))
                .collect();
            r.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
            let top: Vec<String> = r[..5]
                .iter()
                .map(|(c, j)| format!("[{j}] {c:+.2}"))
                .collect();
            println!("label {name}, state {lag} steps later: {}", top.join("  "));
        }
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
    for path in &args.estimator {
        let mut varmap = init_varmap(0, &device)?;
        varmap.load(path)?;
        let net = ForceNet::new(&varmap)?;
        let (mse, zero) = evaluate(&net, &episodes, &val_all, &device)?;
        let path = path.display();
        println!("{path}: MSE {mse:.4} against {zero:.4} answering zero (all windows)");
    }
    let mut varmap = init_varmap(11, &device)?;
    match &args.init {
        // Its own standardisation kept: what a co-trained estimator trains with.
        Some(path) => varmap.load(path)?,
        None => set_normalisation(&varmap, train_eps, &train_idx)?,
    }
    if args.zero_head {
        let data = varmap.data().lock().expect("varmap lock");
        for name in ["head.weight", "head.bias"] {
            let v = &data[name];
            v.set(&v.as_tensor().zeros_like()?)?;
        }
    }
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

/// Pearson correlation of label `axis` with state value `j` taken `lag` steps later, over
/// every step of every episode that has one that far on.
fn correlation(episodes: &[Episode], lag: usize, axis: usize, j: usize) -> f64 {
    let pairs = episodes.iter().flat_map(|e| {
        e.labels
            .iter()
            .zip(e.states.iter().skip(lag))
            .map(move |(l, s)| (l[axis] as f64, s[j] as f64))
    });
    let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, y) in pairs {
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    let cov = sxy / n - sx / n * sy / n;
    let var = (sxx / n - (sx / n).powi(2)) * (syy / n - (sy / n).powi(2));
    cov / var.sqrt().max(1e-12)
}
