//! `train`: trains the stack's models from its own simulation.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use candle_core::Device;
use clap::{Parser, Subcommand};
use force_estimator::manifest::Manifest;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use train::force_data::{rebalance, run_episode, Episode, EpisodeConfig, PushKind};
use train::force_train::{
    adam, evaluate, init_varmap, restore, set_normalisation, snapshot, train_epoch, ForceNet,
    TrainConfig,
};

/// Trains the stack's models in-process on its own simulation; weights and a manifest (the
/// command, the seed, the data, the losses) go into config/models/.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The paper's force estimator: the model-based controller walks the simulated A1 under
    /// the paper's tug pushes (the labels) and leash pushes (labelled zero); 25-step
    /// histories of the 42-value state, rebalanced to at most 20% zero labels, train the
    /// 1-D CNN with MSE and Adam. Validation is on held-out episodes.
    ForceEstimator {
        /// Simulated walking to collect, in seconds (episodes end early on a fall).
        #[arg(long, default_value_t = 8000.0)]
        sim_seconds: f64,
        /// Length of one episode, s (the command is resampled every 10 s).
        #[arg(long, default_value_t = 20.0)]
        episode_s: f64,
        /// Epochs (the paper trains 5; the epoch with the lowest validation loss is kept).
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        #[arg(long, default_value_t = 64)]
        batch_size: usize,
        #[arg(long, default_value_t = 1e-3)]
        learning_rate: f64,
        /// How the pushes reach the trunk: `force` (the schedule's draws as forces,
        /// --newtons-per-m-s per m/s) or `velocity` (the paper's velocity overwrites, which
        /// our model-based controller does not survive).
        #[arg(long, value_enum, default_value_t = PushKindArg::Force)]
        push_kind: PushKindArg,
        /// With --push-kind force: newtons per m/s of the drawn push (one label unit).
        #[arg(long, default_value_t = 100.0)]
        newtons_per_m_s: f64,
        /// Share of the episodes whose pushes act at the leash's handle instead of the centre
        /// of mass (with --push-kind force): a tug on the handle also yaws the trunk.
        #[arg(long, default_value_t = 0.5)]
        handle_fraction: f64,
        /// Gradients are scaled down to this global norm.
        #[arg(long, default_value_t = 1.0)]
        max_grad_norm: f64,
        /// Share of the training windows that may carry a zero label.
        #[arg(long, default_value_t = 0.2)]
        max_zero_fraction: f64,
        /// Share of the episodes held out for validation.
        #[arg(long, default_value_t = 0.1)]
        validation_fraction: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Simulation threads, one world each.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Where the weights and the manifest go.
        #[arg(long, default_value = "config/models")]
        output: PathBuf,
        /// File stem of the weights (`NAME.safetensors`) and manifest (`NAME.json`).
        #[arg(long, default_value = "force_estimator")]
        name: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PushKindArg {
    Force,
    Velocity,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("train: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A progress bar on a terminal; elsewhere (a log, CI) a line every 10%.
fn bar(len: u64, what: &str) -> ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        let pb = ProgressBar::hidden();
        pb.set_length(len);
        let what = what.to_string();
        let started = Instant::now();
        let step = (len / 10).max(1);
        let ticker = pb.clone();
        std::thread::spawn(move || {
            let mut next = step;
            while !ticker.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(500));
                let pos = ticker.position();
                if pos >= next && pos < len {
                    let el = started.elapsed().as_secs_f64();
                    eprintln!(
                        "{what}: {pos}/{len}, {el:.0} s, eta {:.0} s",
                        el / pos as f64 * (len - pos) as f64
                    );
                    next = (pos / step + 1) * step;
                }
            }
        });
        return pb;
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{bar:40}}] {{pos}}/{{len}} {{per_sec}} eta {{eta}}"
        ))
        .expect("a valid template")
        .progress_chars("=> "),
    );
    pb
}

fn model() -> Result<robot_model::RobotModel> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf");
    robot_model::RobotModel::from_urdf_file(&path).with_context(|| format!("{}", path.display()))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::ForceEstimator {
            sim_seconds,
            episode_s,
            epochs,
            batch_size,
            learning_rate,
            push_kind,
            newtons_per_m_s,
            handle_fraction,
            max_grad_norm,
            max_zero_fraction,
            validation_fraction,
            seed,
            threads,
            output,
            name,
        } => {
            anyhow::ensure!(
                sim_seconds > 0.0 && episode_s >= 1.0 && threads > 0 && batch_size > 0,
                "--sim-seconds, --episode-s (>= 1), --threads and --batch-size must be positive"
            );
            anyhow::ensure!(
                (0.0..=1.0).contains(&handle_fraction),
                "--handle-fraction must be in [0, 1]"
            );
            anyhow::ensure!(
                (0.0..1.0).contains(&validation_fraction),
                "--validation-fraction must be in [0, 1)"
            );
            let command_line = std::iter::once("train".to_string())
                .chain(std::env::args().skip(1))
                .collect::<Vec<_>>()
                .join(" ");
            let start = Instant::now();
            let model = model()?;
            let n_episodes = (sim_seconds / episode_s).ceil().max(2.0) as usize;
            let push_kind = match push_kind {
                PushKindArg::Force => PushKind::Force { newtons_per_m_s },
                PushKindArg::Velocity => PushKind::VelocityOverwrite,
            };
            println!(
                "train force-estimator: {n_episodes} episodes of {episode_s} s on {threads} threads, seed {seed}"
            );
            let pb = bar(n_episodes as u64, "simulating episodes");
            let mut episodes: Vec<(usize, Episode)> = std::thread::scope(|scope| {
                let handles: Vec<_> = (0..threads)
                    .map(|t| {
                        let (model, pb) = (&model, &pb);
                        scope.spawn(move || {
                            (t..n_episodes)
                                .step_by(threads)
                                .map(|k| {
                                    let ep = run_episode(
                                        model,
                                        seed.wrapping_mul(1_000_003).wrapping_add(k as u64),
                                        &EpisodeConfig {
                                            duration_s: episode_s,
                                            push_kind,
                                            handle_fraction,
                                            ..EpisodeConfig::default()
                                        },
                                    );
                                    pb.inc(1);
                                    (k, ep)
                                })
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .flat_map(|h| h.join().expect("simulation thread"))
                    .collect()
            });
            pb.finish();
            episodes.sort_by_key(|(k, _)| *k);
            let episodes: Vec<Episode> = episodes.into_iter().map(|(_, e)| e).collect();
            let walked_s: f64 = episodes.iter().map(|e| e.states.len() as f64 * 0.02).sum();
            let falls = episodes.iter().filter(|e| e.fell).count();
            let n_val = ((n_episodes as f64 * validation_fraction).round() as usize)
                .clamp(1, n_episodes - 1);
            let (train_eps, val_eps) = episodes.split_at(n_episodes - n_val);
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xDA7A);
            let mut train_idx = rebalance(train_eps, max_zero_fraction, &mut rng);
            let val_idx = rebalance(val_eps, max_zero_fraction, &mut rng);
            let zero_fraction = |eps: &[Episode], idx: &[(usize, usize)]| {
                idx.iter()
                    .filter(|(e, t)| eps[*e].labels[*t].iter().all(|v| *v == 0.0))
                    .count() as f64
                    / idx.len().max(1) as f64
            };
            let zf = zero_fraction(train_eps, &train_idx);
            println!(
                "{walked_s:.0} s walked, {falls} of {n_episodes} episodes fell; {} training windows ({:.1}% zero labels), {} validation windows from {n_val} held-out episodes; simulation took {:.0} s",
                train_idx.len(),
                100.0 * zf,
                val_idx.len(),
                start.elapsed().as_secs_f64()
            );
            anyhow::ensure!(
                !train_idx.is_empty() && !val_idx.is_empty(),
                "no labelled windows: simulate longer (--sim-seconds)"
            );
            let device = Device::Cpu;
            let varmap = init_varmap(seed, &device)?;
            set_normalisation(&varmap, train_eps, &train_idx)?;
            let net = ForceNet::new(&varmap)?;
            let cfg = TrainConfig {
                epochs,
                batch_size,
                learning_rate,
                max_grad_norm,
                seed,
            };
            let mut opt = adam(&varmap, cfg.learning_rate)?;
            let (v0, zero_loss) = evaluate(&net, val_eps, &val_idx, &device)?;
            println!(
                "before training: validation loss {v0:.5}, answering zero {zero_loss:.5} (m/s)^2"
            );
            let mut train_loss;
            let mut val_loss;
            // The weights kept: those of the epoch with the lowest validation loss.
            let mut best = (v0, 0usize, f64::NAN, snapshot(&varmap)?);
            for epoch in 1..=cfg.epochs {
                let pb = bar(
                    train_idx.len() as u64,
                    &format!("epoch {epoch}/{}", cfg.epochs),
                );
                train_loss = train_epoch(
                    &net,
                    &mut opt,
                    train_eps,
                    &mut train_idx,
                    &cfg,
                    &mut rng,
                    |n| pb.inc(n as u64),
                )?;
                pb.finish_and_clear();
                val_loss = evaluate(&net, val_eps, &val_idx, &device)?.0;
                println!(
                    "epoch {epoch}: train loss {train_loss:.5}, validation loss {val_loss:.5} ({:.0} s)",
                    start.elapsed().as_secs_f64()
                );
                if val_loss < best.0 {
                    best = (val_loss, epoch, train_loss, snapshot(&varmap)?);
                }
            }
            restore(&varmap, &best.3)?;
            let (val_loss, best_epoch, train_loss) = (best.0, best.1, best.2);
            println!("keeping epoch {best_epoch}: validation loss {val_loss:.5}");
            std::fs::create_dir_all(&output)
                .with_context(|| format!("creating {}", output.display()))?;
            let weights = output.join(format!("{name}.safetensors"));
            varmap
                .save(&weights)
                .with_context(|| format!("writing {}", weights.display()))?;
            // What the process will run: the saved file through its own forward pass.
            let bytes = std::fs::read(&weights)?;
            let cnn = force_estimator::ForceCnn::from_safetensors(&bytes)
                .with_context(|| format!("reloading {}", weights.display()))?;
            let check: Vec<(usize, usize)> = val_idx.iter().copied().take(256).collect();
            let (x, _) = train::force_train::batch(val_eps, &check, &device)?;
            let candle_out = net.forward(&x)?.to_vec2::<f32>()?;
            let mut max_diff = 0.0f32;
            for (k, &(e, t)) in check.iter().enumerate() {
                let w: [[f32; 42]; 25] =
                    core::array::from_fn(|i| val_eps[e].states[t + 1 - 25 + i]);
                let ours = cnn.forward(&w);
                for j in 0..3 {
                    max_diff = max_diff.max((ours[j] - candle_out[k][j]).abs());
                }
            }
            println!("the process's forward pass against candle's on {} windows: max difference {max_diff:.2e}", check.len());
            let manifest = Manifest {
                command: command_line,
                seed,
                sim_seconds: walked_s,
                train_samples: train_idx.len(),
                validation_samples: val_idx.len(),
                zero_label_fraction: zf,
                epochs: cfg.epochs,
                best_epoch,
                batch_size: cfg.batch_size,
                learning_rate: cfg.learning_rate,
                train_loss,
                validation_loss: val_loss,
                validation_loss_zero: zero_loss,
                wall_s: start.elapsed().as_secs_f64(),
                weights: format!("{name}.safetensors"),
            };
            let mpath = output.join(format!("{name}.json"));
            manifest.save(&mpath)?;
            println!(
                "wrote {} and {} in {:.0} s",
                weights.display(),
                mpath.display(),
                manifest.wall_s
            );
            println!(
                "train force-estimator validation_loss={val_loss:.5} zero_baseline={zero_loss:.5} train_windows={} wall_s={:.0}",
                train_idx.len(),
                manifest.wall_s
            );
        }
    }
    Ok(())
}
