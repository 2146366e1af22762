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
use train::dagger::{expert_env, rollout, warm_start, DaggerConfig, ExpertDrive, RolloutStats};
use train::force_data::{rebalance, run_episode, Episode, EpisodeConfig, PushKind};
use train::force_train::{
    adam, evaluate, init_varmap, restore, set_normalisation, snapshot, train_epoch, ForceNet,
    TrainConfig,
};
use train::policy_env::PolicyEnvConfig;
use train::policy_train::{ForceInput, RunSettings, Trainer};
use train::ppo::PpoConfig;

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
        /// Length of one episode, s.
        #[arg(long, default_value_t = 20.0)]
        episode_s: f64,
        /// How long each command is held, s: one value, or MIN,MAX for a uniform draw per
        /// command (the planner's commands change several times a second; the shipped
        /// estimator was trained on 10).
        #[arg(long, value_delimiter = ',', default_value = "10")]
        command_hold_s: Vec<f64>,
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
        /// The simulated robot the episodes walk on (`sim::Condition`; `hard` draws each
        /// episode's friction, payload, motors, delay and sensor errors from its training
        /// seed). `ideal` keeps the friction draw of --episode's default (0.5 to 1.25).
        #[arg(long, value_enum, default_value_t = sim::Condition::Ideal)]
        condition: sim::Condition,
        /// Share of the episodes walked on the ideal robot instead of --condition's (spread
        /// evenly through the episodes, the held-out ones included): an estimator trained on
        /// `hard` alone raised false tugs on the ideal robot, which the paper comparison uses.
        #[arg(long, default_value_t = 0.0)]
        ideal_fraction: f64,
        /// Gradients are scaled down to this global norm.
        #[arg(long, default_value_t = 1.0)]
        max_grad_norm: f64,
        /// Share of the training windows that may carry a zero label.
        #[arg(long, default_value_t = 0.2)]
        max_zero_fraction: f64,
        /// Share of the episodes held out for validation.
        #[arg(long, default_value_t = 0.1)]
        validation_fraction: f64,
        /// A training seed, below 1000000000 (sim::seeds: the seeds from there on are the
        /// evaluations').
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

    /// The learned controller: PPO over the paper's environment (config/train/policy.toml:
    /// observation, rewards, commands, terminations, pushes, friction, noise) with the
    /// paper's PPO settings (config/train/ppo.toml), the velocity estimator trained on every
    /// minibatch and the force estimator CNN on windows with tug labels. Writes RUN_DIR/
    /// progress.csv (one row per iteration: returns, episode length, each reward term,
    /// losses, KL, learning rate, steps/s), checkpoints every --checkpoint-every
    /// iterations (continue with --resume), and at the end policy.safetensors (what
    /// `locomotion --controller learned --policy` loads), force_estimator.safetensors and
    /// manifest.json. The paper's scale (2048 envs x 48 steps x 1500 iterations) is days
    /// on two cores: --envs, --steps-per-env and --iterations scale it down.
    Policy {
        /// The environment's table.
        #[arg(long, default_value = "config/train/policy.toml")]
        env_config: PathBuf,
        /// PPO's table.
        #[arg(long, default_value = "config/train/ppo.toml")]
        ppo_config: PathBuf,
        /// Environments (overrides the PPO table's `envs`).
        #[arg(long)]
        envs: Option<usize>,
        /// Steps per environment per iteration (overrides `steps_per_env`).
        #[arg(long)]
        steps_per_env: Option<usize>,
        /// Iterations in all, counting those of a resumed checkpoint (overrides `iterations`).
        #[arg(long)]
        iterations: Option<usize>,
        /// What the policy reads as the force estimate: `estimate` (the co-trained CNN, the
        /// paper's `learned`) or `zero` (`learned-no-est`).
        #[arg(long, value_enum, default_value_t = ForceInput::Estimate)]
        force_input: ForceInput,
        #[arg(long, default_value_t = 50)]
        checkpoint_every: usize,
        /// A training seed, below 1000000000 (sim::seeds: the seeds from there on are the
        /// evaluations').
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Threads stepping the environments.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Where the CSV, the checkpoints and the trained files go.
        #[arg(long, default_value = "runs/policy")]
        run_dir: PathBuf,
        /// Continue from this checkpoint (RUN_DIR/checkpoints/iter_NNNNNN.safetensors).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Warm start first: this many DAgger iterations from the model-based controller
        /// (0: PPO from scratch; ignored with --resume). Each gathers --dagger-envs x
        /// --dagger-steps labelled steps (commands within the expert's limits, no pushes).
        #[arg(long, default_value_t = 0)]
        dagger_iterations: usize,
        #[arg(long, default_value_t = 16)]
        dagger_envs: usize,
        #[arg(long, default_value_t = 100)]
        dagger_steps: usize,
        /// PPO's action noise after a warm start (std of the actions, 0.25 rad per unit).
        #[arg(long, default_value_t = 0.3)]
        fine_tune_action_std: f64,
        /// PPO's starting learning rate after a warm start (it then adapts to the KL).
        #[arg(long, default_value_t = 1e-4)]
        fine_tune_learning_rate: f64,
        /// DAgger: the expert's share falls by this factor per iteration (from 1).
        #[arg(long, default_value_t = 0.7)]
        dagger_beta_decay: f64,
        /// DAgger: when the student drives, the expert's trot clock follows the diagonal pair
        /// it puts down (measured: no lower imitation error, see docs/locomotion-history.md).
        #[arg(long)]
        dagger_follow_contacts: bool,
        /// DAgger: how the expert drives its steps: held-label (its previous step's label
        /// held as the policy's PD target, the student's own interface, with a 0.4 s trot
        /// and softer loops) or physics-rate (its own 500 Hz commands, its own settings).
        #[arg(long, value_enum, default_value_t = ExpertDrive::HeldLabel)]
        dagger_expert_drive: ExpertDrive,
        /// DAgger: noise (std, action units) on the actions the held expert drives with, its
        /// labels clean (DART: the data show it recovering from a student's errors).
        #[arg(long, default_value_t = 0.0)]
        dagger_drive_noise: f64,
        /// DAgger: share of its command draws that stand still (0: the paper's draws, which
        /// stand only when the planar part is under 0.1 m/s, turning or not).
        #[arg(long, default_value_t = 0.0)]
        dagger_standing_share: f64,
        /// DAgger: passes over everything gathered, per iteration.
        #[arg(long, default_value_t = 4)]
        dagger_epochs: usize,
        /// DAgger: the warm start's episodes carry the push schedules as forces on the trunk
        /// (the held expert falls under these a third as often as under the overwrites), so
        /// the data show it recovering.
        #[arg(long)]
        dagger_force_pushes: bool,
        /// How PPO's pushes reach the trunk (overrides the env table's `pushes.kind`, and a
        /// resumed checkpoint's): velocity-overwrite (the paper's) or force (the same draws
        /// as forces, `pushes.newtons_per_m_s` per m/s, like the eval's pushes).
        #[arg(long, value_enum)]
        push_kind: Option<train::policy_env::PushMedium>,
        /// The simulated robot the episodes walk (overrides the env table's `condition`, and
        /// a resumed checkpoint's): `hard` draws friction, payload, motor strength, delay and
        /// sensor errors per episode from the training seeds, as `eval --condition hard`
        /// draws them per trial from the evaluation's.
        #[arg(long, value_enum)]
        condition: Option<sim::condition::Condition>,
        /// The physics step, s (overrides the env table's `physics_dt_s`, and a resumed
        /// checkpoint's; the paper's 0.005).
        #[arg(long)]
        physics_dt_s: Option<f64>,
        /// The physics solver's iterations (overrides `solver_iterations`, and a resumed
        /// checkpoint's).
        #[arg(long)]
        solver_iterations: Option<usize>,
        /// Keep the warm start in PPO: add this weight times the actor's mean squared error
        /// against the DAgger data's expert labels to PPO's loss (0: PPO alone, the paper).
        /// The data travel in the checkpoints.
        #[arg(long, default_value_t = 0.0)]
        imitation_coef: f64,
        /// The imitation weight's factor per PPO iteration.
        #[arg(long, default_value_t = 1.0)]
        imitation_decay: f64,
        /// With --resume: --imitation-coef and --imitation-decay replace the checkpoint's,
        /// counting from its iteration (a new stage, not an exact continuation; without this
        /// flag they must be the checkpoint's). The run's later checkpoints resume with the
        /// new values.
        #[arg(long, requires = "resume")]
        retune_imitation: bool,
        /// With --resume: this `[command]` table (a TOML file of `CommandConfig`'s fields,
        /// config/train/command-single-axis.toml for one) replaces the checkpoint's command
        /// draws from its iteration on; the run's later checkpoints keep it.
        #[arg(long, requires = "resume")]
        resume_command: Option<PathBuf>,
        /// With --resume: this `[rewards]` table (a TOML file of `RewardConfig`'s fields,
        /// config/train/rewards-tight-tracking.toml for one) replaces the checkpoint's reward
        /// from its iteration on; the run's later checkpoints keep it.
        #[arg(long, requires = "resume")]
        resume_rewards: Option<PathBuf>,
        /// The first N environments act with the actor's mean action, no exploration noise,
        /// and only their windows train the co-trained force estimator (0: all explore and
        /// train it, the paper's; under the noise the tug is blurred, docs/locomotion-history.md). With --resume:
        /// replaces the checkpoint's (default: keep it).
        #[arg(long)]
        force_clean_envs: Option<usize>,
        /// The co-trained force estimator draws its minibatches from a ring of the last N
        /// selected windows (0: the rollout's windows alone, the paper's; a rollout of our
        /// few environments holds a handful of tugs). The ring is saved in the checkpoints
        /// (N x 4.2 kB). With --resume: replaces the checkpoint's (default: keep it).
        #[arg(long)]
        force_replay_windows: Option<usize>,
        /// With a ring: minibatches drawn from it per iteration (0: as many as the rollout's
        /// selected windows make). With --resume: replaces the checkpoint's (default: keep it).
        #[arg(long)]
        force_replay_batches: Option<usize>,
        /// With --resume: start the co-trained force estimator afresh (new weights from the
        /// seed and the checkpoint's iteration, zero output, new optimiser, standardisation
        /// from the next rollout); the policy and any replay ring stay.
        #[arg(long, requires = "resume")]
        force_reinit: bool,
        /// Weight of a mirror-symmetry term in PPO's loss: the actor's mean on each
        /// observation mirrored left-right against the mirror of its mean (0: none, the
        /// paper's; the learned policies were lopsided, docs/locomotion.md).
        /// With --resume: replaces the checkpoint's (default: keep it).
        #[arg(long)]
        symmetry_coef: Option<f64>,
        /// Each stage is measured over this many environments x policy steps (the student
        /// alone, its mean action), with and without the paper's pushes.
        #[arg(long, default_value_t = 16)]
        eval_envs: usize,
        #[arg(long, default_value_t = 500)]
        eval_steps: usize,
    },
    /// Ships a finished `train policy` run: RUN_DIR's policy.safetensors as OUTPUT/NAME.safetensors,
    /// its co-trained force estimator as NAME_force_estimator.safetensors (when the policy
    /// read the estimate), and NAME.json with every command of the resume chain (oldest
    /// first), their wall times, the seed, the stages' figures and the configs.
    Ship {
        run_dir: PathBuf,
        #[arg(long)]
        name: String,
        /// One line on what the weights are, for the manifest.
        #[arg(long)]
        what: String,
        #[arg(long, default_value = "config/models")]
        output: PathBuf,
        /// Also keep the run's final checkpoint in OUTPUT/NAME-checkpoints/, with the manifest
        /// beside it and the CSVs of every run of the chain back to the last shipped
        /// checkpoint (RUN-progress.csv), so a later run can resume from it and ship its
        /// whole history.
        #[arg(long)]
        keep_checkpoint: bool,
        /// Where it was trained (default: this machine's cores, CPU only).
        #[arg(long)]
        machine: Option<String>,
    },
    /// Writes a `train policy` checkpoint's policy and co-trained force estimator as the
    /// files a finished run writes (OUTPUT_DIR/policy.safetensors and
    /// force_estimator.safetensors), for `eval --learned` or `locomotion --policy`, and,
    /// from the run's record beside the checkpoint, its manifest.json, so `train ship
    /// OUTPUT_DIR` ships the checkpoint with its chain's commands (a run stopped past a
    /// checkpoint that tested better than its end).
    CheckpointWeights {
        /// RUN_DIR/checkpoints/iter_NNNNNN.safetensors.
        checkpoint: PathBuf,
        #[arg(long)]
        output_dir: PathBuf,
    },
    /// Draws a `train policy` run's curves (RUN_DIR/progress.csv) as an SVG: returns,
    /// episode length, falls, tracking error, losses, KL, learning rate, steps/s and each
    /// reward term against iterations.
    Plot {
        /// The run's CSV.
        csv: PathBuf,
        /// The SVG to write (default: beside the CSV, `progress.svg`).
        #[arg(long)]
        output: Option<PathBuf>,
    },
    /// Measures the training environment's throughput: environment steps per second on
    /// worker threads as `train policy` steps them, driven by a walking policy (its own
    /// velocity estimate, no force input) so that episodes last as they do once training
    /// walks. Runs the baseline (the environment before the throughput work: the ideal robot,
    /// two solver iterations, 2 ms physics) and the config's settings in the same process, and prints each
    /// one's policy-step time over all envs (median, p99), steps/s, falls and tracking error,
    /// and the ratio. The figure leaves out the networks' passes and PPO's update, which
    /// `train policy` reports per iteration (env, nets, update).
    BenchEnv {
        /// The environment's table whose settings are measured against the baseline.
        #[arg(long, default_value = "config/train/policy.toml")]
        env_config: PathBuf,
        /// The walking policy that drives the environments.
        #[arg(long, default_value = "config/models/policy.safetensors")]
        policy: PathBuf,
        #[arg(long, default_value_t = 96)]
        envs: usize,
        /// Policy steps (50 Hz) per measurement.
        #[arg(long, default_value_t = 250)]
        steps: usize,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Seed of the episodes (a training seed).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The simulated robot measured (overrides the table's `condition`).
        #[arg(long, value_enum)]
        condition: Option<sim::condition::Condition>,
    },
    /// Prints a `train policy` run's CSV summed over windows of iterations: falls per
    /// simulated minute (comparable across runs with different batches), and the window's
    /// mean return, tracking error, KL, learning rate and steps/s.
    Windows {
        /// The run's CSV (RUN_DIR/progress.csv, or a kept one in config/models/NAME-checkpoints/).
        csv: PathBuf,
        /// Iterations per window; windows start at multiples of it.
        #[arg(long, default_value_t = 100)]
        every: u64,
        /// The policy step the run used, s (the env config's `policy_dt_s`; the paper's 0.02).
        #[arg(long, default_value_t = train::policy_env::PolicyEnvConfig::default().policy_dt_s)]
        policy_dt_s: f64,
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

/// A line above the bar on a terminal, on stdout in a log.
fn say(pb: &ProgressBar, line: String) {
    if pb.is_hidden() {
        println!("{line}");
    } else {
        pb.println(line);
    }
}

fn bench_env(
    env_config: &Path,
    policy: &Path,
    envs: usize,
    steps: usize,
    threads: usize,
    seed: u64,
    condition: Option<sim::condition::Condition>,
) -> Result<()> {
    use train::bench::bench_env;
    if envs == 0 || steps == 0 || threads == 0 {
        anyhow::bail!("--envs, --steps and --threads must be at least 1");
    }
    let model = model()?;
    let mut configured: PolicyEnvConfig = stack_config::load(env_config)?;
    if let Some(c) = condition {
        configured.condition = c;
    }
    let bytes = std::fs::read(policy).with_context(|| format!("reading {}", policy.display()))?;
    let policy = locomotion::policy::LearnedPolicy::from_safetensors(&bytes, model.default_pose)
        .with_context(|| format!("{}", policy.display()))?;
    let baseline = PolicyEnvConfig {
        condition: sim::condition::Condition::Ideal,
        solver_iterations: 2,
        physics_dt_s: 0.002,
        ..configured
    };
    println!(
        "bench-env: {envs} envs x {steps} policy steps on {threads} threads, seed {seed}, driven by the policy; \
         baseline: ideal robot, 2 solver iterations, 2 ms physics; configured ({}): {}, {} solver iteration(s), {} ms physics",
        env_config.display(),
        configured.condition.name(),
        configured.solver_iterations,
        configured.physics_dt_s * 1e3
    );
    let mut figures = Vec::new();
    for (name, config) in [("baseline", baseline), ("configured", configured)] {
        let b = bench_env(&model, config, &policy, envs, steps, threads, seed);
        println!(
            "bench-env {name:10} condition={} solver_iterations={} physics_dt_ms={} step_ms median={:.2} p99={:.2} env_steps_per_s={:.0} falls={} tracking_error_m_s={:.3}",
            config.condition.name(),
            config.solver_iterations,
            config.physics_dt_s * 1e3,
            b.step_quantile_s(0.5) * 1e3,
            b.step_quantile_s(0.99) * 1e3,
            b.env_steps_per_s(),
            b.falls,
            b.tracking_error_m_s
        );
        figures.push(b);
    }
    println!(
        "ratio configured/baseline env_steps_per_s={:.2} median_step={:.2}",
        figures[1].env_steps_per_s() / figures[0].env_steps_per_s(),
        figures[1].step_quantile_s(0.5) / figures[0].step_quantile_s(0.5)
    );
    Ok(())
}

fn model() -> Result<robot_model::RobotModel> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf");
    robot_model::RobotModel::from_urdf_file(&path).with_context(|| format!("{}", path.display()))
}

fn run(cli: Cli) -> Result<()> {
    // Training and tuning draw from their own seeds; evaluations judge on the others.
    match &cli.command {
        Command::Policy { seed, .. }
        | Command::ForceEstimator { seed, .. }
        | Command::BenchEnv { seed, .. } => sim::seeds::check_training(*seed).context("--seed")?,
        _ => {}
    }
    match cli.command {
        Command::BenchEnv {
            env_config,
            policy,
            envs,
            steps,
            threads,
            seed,
            condition,
        } => bench_env(&env_config, &policy, envs, steps, threads, seed, condition)?,
        Command::Policy {
            env_config,
            ppo_config,
            envs,
            steps_per_env,
            iterations,
            force_input,
            checkpoint_every,
            seed,
            threads,
            run_dir,
            resume,
            dagger_iterations,
            dagger_envs,
            dagger_steps,
            fine_tune_action_std,
            fine_tune_learning_rate,
            dagger_beta_decay,
            dagger_follow_contacts,
            dagger_expert_drive,
            dagger_epochs,
            dagger_drive_noise,
            dagger_standing_share,
            dagger_force_pushes,
            push_kind,
            condition,
            physics_dt_s,
            solver_iterations,
            imitation_coef,
            imitation_decay,
            retune_imitation,
            resume_command,
            resume_rewards,
            force_clean_envs,
            force_replay_windows,
            force_replay_batches,
            force_reinit,
            symmetry_coef,
            eval_envs,
            eval_steps,
        } => {
            let mut env: PolicyEnvConfig = stack_config::load(&env_config)?;
            if let Some(k) = push_kind {
                env.pushes.kind = k;
            }
            let simulation = train::policy_env::Simulation {
                condition,
                physics_dt_s,
                solver_iterations,
            };
            simulation.apply(&mut env);
            stack_config::check(&env).map_err(|e| {
                anyhow::anyhow!("{} with this command line: {e}", env_config.display())
            })?;
            let resume_command: Option<train::policy_env::CommandConfig> = resume_command
                .map(|path| stack_config::load(&path))
                .transpose()?;
            let resume_rewards: Option<train::policy_env::RewardConfig> = resume_rewards
                .map(|path| stack_config::load(&path))
                .transpose()?;
            let mut ppo: PpoConfig = stack_config::load(&ppo_config)?;
            ppo.envs = envs.unwrap_or(ppo.envs);
            ppo.steps_per_env = steps_per_env.unwrap_or(ppo.steps_per_env);
            ppo.iterations = iterations.unwrap_or(ppo.iterations);
            anyhow::ensure!(
                ppo.envs > 0 && ppo.steps_per_env > 0 && threads > 0 && checkpoint_every > 0,
                "--envs, --steps-per-env, --threads and --checkpoint-every must be positive"
            );
            anyhow::ensure!(
                symmetry_coef.is_none_or(|c| c >= 0.0 && c.is_finite()),
                "--symmetry-coef must be a finite number, zero or more"
            );
            anyhow::ensure!(
                force_clean_envs.is_none_or(|c| c <= ppo.envs),
                "--force-clean-envs {} is more than the {} environments",
                force_clean_envs.unwrap_or(0),
                ppo.envs
            );
            let settings = RunSettings {
                seed,
                threads,
                force_input,
                checkpoint_every,
                imitation_coef,
                imitation_decay,
                force_clean_envs: force_clean_envs.unwrap_or(0),
                force_replay_windows: force_replay_windows.unwrap_or(0),
                force_replay_batches: force_replay_batches.unwrap_or(0),
                symmetry_coef: symmetry_coef.unwrap_or(0.0),
                ..RunSettings::default()
            };
            anyhow::ensure!(
                (0.0..=1.0).contains(&dagger_standing_share),
                "--dagger-standing-share must be within [0, 1]"
            );
            anyhow::ensure!(
                dagger_drive_noise.is_finite() && dagger_drive_noise >= 0.0,
                "--dagger-drive-noise must be a finite std >= 0"
            );
            anyhow::ensure!(
                imitation_coef >= 0.0 && (0.0..=1.0).contains(&imitation_decay),
                "--imitation-coef must be >= 0 and --imitation-decay within [0, 1]"
            );
            anyhow::ensure!(
                imitation_coef == 0.0 || dagger_iterations > 0 || resume.is_some(),
                "--imitation-coef needs a warm start's data: --dagger-iterations > 0 (or --resume from a run that had one)"
            );
            let command_line = std::iter::once("train".to_string())
                .chain(std::env::args().skip(1))
                .collect::<Vec<_>>()
                .join(" ");
            let dagger = DaggerConfig {
                iterations: dagger_iterations,
                envs: dagger_envs,
                steps_per_env: dagger_steps,
                beta_decay: dagger_beta_decay,
                epochs: dagger_epochs,
                standing_share: dagger_standing_share,
                force_pushes: dagger_force_pushes,
                expert: train::dagger::ExpertSettings {
                    follow_contacts: dagger_follow_contacts,
                    drive_noise_std: dagger_drive_noise,
                    ..train::dagger::ExpertSettings::for_drive(dagger_expert_drive)
                },
                seed,
                threads,
                ..DaggerConfig::default()
            };
            let stages = StageOptions {
                dagger,
                fine_tune_action_std,
                fine_tune_learning_rate,
                eval_envs,
                eval_steps,
            };
            train_policy(
                &model()?,
                env,
                ppo,
                settings,
                &stages,
                &run_dir,
                resume.as_deref(),
                retune_imitation,
                push_kind,
                resume_command,
                resume_rewards,
                force_clean_envs,
                force_replay_windows,
                force_replay_batches,
                force_reinit,
                symmetry_coef,
                simulation,
                &command_line,
            )?;
        }
        Command::CheckpointWeights {
            checkpoint,
            output_dir,
        } => {
            std::fs::create_dir_all(&output_dir)
                .with_context(|| format!("creating {}", output_dir.display()))?;
            let (policy, force) = (
                output_dir.join("policy.safetensors"),
                output_dir.join("force_estimator.safetensors"),
            );
            let (np, nf) = train::policy_train::checkpoint_weights(&checkpoint, &policy, &force)?;
            reload_run_files(&model()?, &policy, &force)?;
            println!(
                "{} -> {} ({np} tensors), {} ({nf} tensors)",
                checkpoint.display(),
                policy.display(),
                force.display()
            );
            // With the run's record beside the checkpoint, DIR ships like a finished run.
            if train::ship::checkpoint_run_path(&checkpoint).exists() {
                let m = train::ship::checkpoint_as_run_manifest(&checkpoint)?;
                let path = output_dir.join("manifest.json");
                std::fs::write(&path, serde_json::to_string_pretty(&m)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                println!(
                    "{} (`train ship {}` ships it)",
                    path.display(),
                    output_dir.display()
                );
            }
        }
        Command::Ship {
            run_dir,
            name,
            what,
            output,
            keep_checkpoint,
            machine,
        } => ship(&run_dir, &name, &what, &output, keep_checkpoint, machine)?,
        Command::Windows {
            csv,
            every,
            policy_dt_s,
        } => {
            let text = std::fs::read_to_string(&csv)
                .with_context(|| format!("reading {}", csv.display()))?;
            let ws = train::windows::windows(&text, every, policy_dt_s)
                .with_context(|| format!("{}", csv.display()))?;
            print!("{}", train::windows::table(&ws));
        }
        Command::Plot { csv, output } => {
            let text = std::fs::read_to_string(&csv)
                .with_context(|| format!("reading {}", csv.display()))?;
            let svg = train::plot::svg(&text).with_context(|| format!("{}", csv.display()))?;
            let out = output.unwrap_or_else(|| csv.with_file_name("progress.svg"));
            std::fs::write(&out, svg).with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {}", out.display());
        }
        Command::ForceEstimator {
            sim_seconds,
            episode_s,
            command_hold_s,
            epochs,
            batch_size,
            learning_rate,
            push_kind,
            newtons_per_m_s,
            handle_fraction,
            ideal_fraction,
            max_grad_norm,
            max_zero_fraction,
            validation_fraction,
            seed,
            threads,
            output,
            name,
            condition,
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
                (0.0..=1.0).contains(&ideal_fraction),
                "--ideal-fraction must be in [0, 1]"
            );
            let command_hold_s = match command_hold_s[..] {
                [s] => (s, s),
                [lo, hi] => (lo, hi),
                _ => anyhow::bail!("--command-hold-s takes one value or MIN,MAX"),
            };
            anyhow::ensure!(
                command_hold_s.0 >= 0.02 && command_hold_s.1 >= command_hold_s.0,
                "--command-hold-s: at least 0.02 s, MIN no more than MAX (got {command_hold_s:?})"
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
                                        sim::seeds::training_stream(
                                            seed.wrapping_mul(1_000_003).wrapping_add(k as u64),
                                        ),
                                        &EpisodeConfig {
                                            duration_s: episode_s,
                                            push_kind,
                                            handle_fraction,
                                            condition: (condition != sim::Condition::Ideal
                                                && !ideal_episode(k, ideal_fraction))
                                            .then_some(condition),
                                            command_hold_s,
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
                condition: condition.name().to_string(),
                ideal_fraction,
                seed_range: Some([sim::seeds::TRAINING.start, sim::seeds::TRAINING.end]),
                command_hold_s: [command_hold_s.0, command_hold_s.1],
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

/// What `train policy` writes beside the trained files.
#[derive(Debug, serde::Serialize)]
struct PolicyManifest<'a> {
    command: &'a str,
    seed: u64,
    /// The simulated robot the episodes walked (`sim::condition`).
    condition: &'static str,
    /// The seeds its episodes may draw (`sim::seeds::TRAINING`): no evaluation judges on
    /// these.
    seed_range: [u64; 2],
    force_input: ForceInput,
    envs: usize,
    steps_per_env: usize,
    iterations: usize,
    env_steps: u64,
    wall_s: f64,
    /// Of this invocation (a resumed run counts only its own part).
    steps_per_s: f64,
    resumed_from: Option<String>,
    final_metrics: &'a train::policy_train::IterationStats,
    /// What each stage buys: the student alone after each, and the model-based expert.
    stages: &'a [StageResult],
    policy: &'static str,
    force_estimator: &'static str,
    env_config: PolicyEnvConfig,
    ppo_config: PpoConfig,
}

/// Whether episode `k` of a force-estimator run walks the ideal robot: a share `fraction` of
/// the episodes, spread evenly (every hundred consecutive ones hold the same count).
fn ideal_episode(k: usize, fraction: f64) -> bool {
    let slot = (k * 37) % 100;
    (slot as f64) < fraction * 100.0
}

/// A run's policy and force-estimator files through the loaders of the processes that will
/// run them (`locomotion`, `force-estimator`), so a file they would refuse is caught here.
fn reload_run_files(model: &robot_model::RobotModel, policy: &Path, force: &Path) -> Result<()> {
    locomotion::policy::LearnedPolicy::from_safetensors(
        &std::fs::read(policy)?,
        model.default_pose,
    )
    .with_context(|| format!("reloading {}", policy.display()))?;
    force_estimator::ForceCnn::from_safetensors(&std::fs::read(force)?)
        .with_context(|| format!("reloading {}", force.display()))?;
    Ok(())
}

/// What `train policy` writes beside each checkpoint (`train::ship::checkpoint_run_path`):
/// the history of a run that may never reach its manifest.
#[derive(Debug, serde::Serialize)]
struct CheckpointRun<'a> {
    command: &'a str,
    iteration: usize,
    /// From this invocation's start to the checkpoint.
    wall_s: f64,
    resumed_from: Option<String>,
    stages: &'a [StageResult],
}

struct StageOptions {
    dagger: DaggerConfig,
    fine_tune_action_std: f64,
    fine_tune_learning_rate: f64,
    eval_envs: usize,
    eval_steps: usize,
}

/// One stage's measurement: in the expert's environment (no pushes, its command limits) and
/// in the paper's (pushes on).
#[derive(Debug, Clone, serde::Serialize)]
struct StageResult {
    stage: String,
    without_pushes: RolloutStats,
    with_pushes: RolloutStats,
}

fn measure(
    model: &robot_model::RobotModel,
    net: &train::ppo::ActorCritic,
    env: PolicyEnvConfig,
    o: &StageOptions,
    stage: &str,
    beta: f64,
) -> Result<StageResult> {
    let run = |e: PolicyEnvConfig| {
        rollout(
            model,
            net,
            e,
            o.eval_envs,
            o.eval_steps,
            beta,
            0xE7A1,
            o.dagger.threads,
            &o.dagger.expert,
        )
        .map(|(_, stats)| stats)
    };
    let without = run(expert_env(env))?;
    let mut pushed = env;
    // The expert's command range, so that only the pushes differ.
    pushed.command = expert_env(env).command;
    let with = run(pushed)?;
    let r = StageResult {
        stage: stage.into(),
        without_pushes: without,
        with_pushes: with,
    };
    for (what, x) in [("no pushes", &r.without_pushes), ("pushes", &r.with_pushes)] {
        println!(
            "stage {stage:<12} {what:<9}: reward/step {:.4}, falls {} ({:.2}/min), tracking {:.3} m/s, yaw {:.3} rad/s over {} steps",
            x.mean_reward_per_step, x.falls, x.falls_per_min, x.tracking_error_m_s, x.yaw_error_rad_s, x.steps
        );
    }
    Ok(r)
}

#[allow(clippy::too_many_arguments)]
fn train_policy(
    model: &robot_model::RobotModel,
    env: PolicyEnvConfig,
    ppo: PpoConfig,
    settings: RunSettings,
    stage_opts: &StageOptions,
    run_dir: &Path,
    resume: Option<&Path>,
    retune_imitation: bool,
    push_kind: Option<train::policy_env::PushMedium>,
    resume_command: Option<train::policy_env::CommandConfig>,
    resume_rewards: Option<train::policy_env::RewardConfig>,
    force_clean_envs: Option<usize>,
    force_replay_windows: Option<usize>,
    force_replay_batches: Option<usize>,
    force_reinit: bool,
    symmetry_coef: Option<f64>,
    simulation: train::policy_env::Simulation,
    command_line: &str,
) -> Result<()> {
    use std::io::Write;
    let start = Instant::now();
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let mut trainer = Trainer::new(model, env, ppo, settings)?;
    if let Some(path) = resume {
        let resumed = if retune_imitation {
            trainer.load_checkpoint_retuning_imitation(path)
        } else {
            trainer.load_checkpoint(path)
        };
        resumed.with_context(|| format!("resuming from {}", path.display()))?;
        if retune_imitation {
            println!(
                "imitation term retuned: weight {} x {}^(iteration - {})",
                settings.imitation_coef, settings.imitation_decay, trainer.iteration
            );
        }
        if let Some(k) = push_kind {
            trainer.set_push_medium(k);
        }
        trainer.set_simulation(simulation);
        if let Some(c) = resume_command {
            trainer.set_command(c);
        }
        if let Some(r) = resume_rewards {
            trainer.set_rewards(r);
        }
        if let Some(n) = force_clean_envs {
            trainer.set_force_clean_envs(n);
        }
        if let Some(c) = symmetry_coef {
            trainer.set_symmetry_coef(c);
        }
        if let Some(n) = force_replay_windows {
            trainer.set_force_replay(n);
        }
        if let Some(n) = force_replay_batches {
            trainer.set_force_replay_batches(n);
        }
        if force_reinit {
            let seed = settings
                .seed
                .wrapping_add(7)
                .wrapping_add(trainer.iteration as u64);
            trainer.reinit_force_estimator(seed)?;
            println!("force estimator started afresh (seed {seed})");
        }
    }
    let mut stages = Vec::new();
    if resume.is_none() && stage_opts.dagger.iterations > 0 {
        stages.push(measure(
            model,
            &trainer.net,
            env,
            stage_opts,
            "expert",
            1.0,
        )?);
        stages.push(measure(
            model,
            &trainer.net,
            env,
            stage_opts,
            "untrained",
            0.0,
        )?);
        let d = &stage_opts.dagger;
        println!(
            "dagger: {} iterations of {} envs x {} steps from the model-based controller",
            d.iterations, d.envs, d.steps_per_env
        );
        let dagger_csv = run_dir.join("dagger.csv");
        let mut f = std::fs::File::create(&dagger_csv)
            .with_context(|| format!("creating {}", dagger_csv.display()))?;
        writeln!(f, "iteration,beta,samples,actor_loss,velocity_loss,expert_share,reward_per_step,falls,tracking_error_m_s,yaw_error_rad_s")?;
        let t0 = Instant::now();
        let (_, gathered) = warm_start(model, &trainer.net, env, d, |s| {
            let r = s.rollout;
            println!(
                "dagger {:3}: beta {:.3} samples {} actor loss {:.4} velocity loss {:.4} | reward/step {:.4} falls {} tracking {:.3} m/s ({:.0} s)",
                s.iteration, s.beta, s.samples, s.actor_loss, s.velocity_loss, r.mean_reward_per_step, r.falls, r.tracking_error_m_s, t0.elapsed().as_secs_f64()
            );
            let _ = writeln!(
                f,
                "{},{},{},{},{},{},{},{},{},{}",
                s.iteration,
                s.beta,
                s.samples,
                s.actor_loss,
                s.velocity_loss,
                r.expert_share,
                r.mean_reward_per_step,
                r.falls,
                r.tracking_error_m_s,
                r.yaw_error_rad_s
            );
        })?;
        if settings.imitation_coef > 0.0 {
            trainer.set_imitation(gathered.observations(), gathered.labels())?;
            println!(
                "imitation term: {} expert-labelled states, weight {} x {}^iteration",
                gathered.len(),
                settings.imitation_coef,
                settings.imitation_decay
            );
        }
        // Fine-tuning keeps the warm start's command draws (the student never walked
        // sideways faster than the expert's 0.3 m/s; its standing share) and turns the
        // paper's pushes on.
        let mut fine_tune = env;
        fine_tune.command = expert_env(env).command;
        fine_tune.command.standing_share = d.standing_share;
        trainer.after_warm_start(
            stage_opts.fine_tune_action_std,
            stage_opts.fine_tune_learning_rate,
            fine_tune,
        )?;
        trainer.save_policy(&run_dir.join("dagger_policy.safetensors"))?;
        stages.push(measure(
            model,
            &trainer.net,
            env,
            stage_opts,
            "dagger",
            0.0,
        )?);
    }
    let first = trainer.iteration;
    anyhow::ensure!(
        first < ppo.iterations,
        "the checkpoint is at iteration {first}, --iterations is {}: nothing to do",
        ppo.iterations
    );
    println!(
        "train policy: {} envs x {} steps, iterations {first}..{}, force input {:?}, seed {}, {} threads -> {}",
        ppo.envs,
        ppo.steps_per_env,
        ppo.iterations,
        settings.force_input,
        settings.seed,
        settings.threads,
        run_dir.display()
    );
    let csv_path = run_dir.join("progress.csv");
    let fresh = resume.is_none() || !csv_path.exists();
    if !fresh {
        let dropped = train::policy_train::truncate_progress_csv(&csv_path, first)
            .with_context(|| format!("trimming {}", csv_path.display()))?;
        if dropped > 0 {
            println!(
                "{}: dropped {dropped} rows from iteration {first} on (the resume computes them again)",
                csv_path.display()
            );
        }
    }
    let mut csv = std::fs::OpenOptions::new()
        .create(true)
        .append(!fresh)
        .write(true)
        .truncate(fresh)
        .open(&csv_path)
        .with_context(|| format!("opening {}", csv_path.display()))?;
    if fresh {
        writeln!(csv, "{}", train::policy_train::IterationStats::csv_header())?;
    }
    let per_iteration = (ppo.envs * ppo.steps_per_env) as u64;
    let pb = bar(per_iteration * (ppo.iterations - first) as u64, "env steps");
    let mut last = None;
    let mut steps_done = 0u64;
    for _ in first..ppo.iterations {
        let s = trainer.iteration()?;
        writeln!(csv, "{}", s.csv_row())?;
        csv.flush()?;
        pb.inc(per_iteration);
        steps_done += per_iteration;
        say(&pb, format!(
            "iteration {:5}: return {:8.3} episode {:5.1} s falls {:3} tracking {:.3} m/s | value {:.4} velocity {:.4} force {:.4}{} kl {:.4} lr {:.1e} std {:.3} | {:.0} steps/s (env {:.1} s, nets {:.1} s), update {:.1} s",
            s.iteration, s.mean_return, s.mean_episode_s, s.falls, s.tracking_error_m_s,
            s.value_loss, s.velocity_loss, s.force_loss,
            if s.symmetry_loss.is_nan() { String::new() } else { format!(" symmetry {:.4}", s.symmetry_loss) },
            s.kl, s.learning_rate, s.action_std, s.steps_per_s, s.rollout_env_s, s.rollout_nets_s, s.update_s
        ));
        if trainer.iteration.is_multiple_of(settings.checkpoint_every) {
            let p = trainer.save_checkpoint(&run_dir.join("checkpoints"))?;
            // The run so far, so a run stopped before its end can still be shipped later.
            let record = train::ship::checkpoint_run_path(&p);
            let run = CheckpointRun {
                command: command_line,
                iteration: trainer.iteration,
                wall_s: start.elapsed().as_secs_f64(),
                resumed_from: resume.map(|p| p.display().to_string()),
                stages: &stages,
            };
            std::fs::write(&record, serde_json::to_string_pretty(&run)?)
                .with_context(|| format!("writing {}", record.display()))?;
            say(&pb, format!("checkpoint {}", p.display()));
        }
        last = Some(s);
    }
    pb.finish_and_clear();
    let last = last.expect("at least one iteration");
    let policy = run_dir.join("policy.safetensors");
    trainer.save_policy(&policy)?;
    let force = run_dir.join("force_estimator.safetensors");
    trainer.save_force_estimator(&force)?;
    reload_run_files(model, &policy, &force)?;
    stages.push(measure(model, &trainer.net, env, stage_opts, "ppo", 0.0)?);
    let wall_s = start.elapsed().as_secs_f64();
    let manifest = PolicyManifest {
        command: command_line,
        seed: settings.seed,
        condition: trainer.env_config.condition.name(),
        seed_range: [sim::seeds::TRAINING.start, sim::seeds::TRAINING.end],
        force_input: settings.force_input,
        envs: ppo.envs,
        steps_per_env: ppo.steps_per_env,
        iterations: ppo.iterations,
        env_steps: trainer.env_steps,
        wall_s,
        steps_per_s: steps_done as f64 / wall_s,
        resumed_from: resume.map(|p| p.display().to_string()),
        final_metrics: &last,
        stages: &stages,
        policy: "policy.safetensors",
        force_estimator: "force_estimator.safetensors",
        env_config: trainer.env_config,
        ppo_config: ppo,
    };
    let mpath = run_dir.join("manifest.json");
    std::fs::write(&mpath, serde_json::to_string_pretty(&manifest)?)
        .with_context(|| format!("writing {}", mpath.display()))?;
    println!(
        "train policy iterations={} env_steps={} return={:.3} falls={} wall_s={wall_s:.0} steps_per_s={:.0} -> {}",
        ppo.iterations,
        trainer.env_steps,
        last.mean_return,
        last.falls,
        manifest.steps_per_s,
        run_dir.display()
    );
    Ok(())
}

/// A run directory's last component, which prefixes its files in NAME-checkpoints/.
fn dir_name(dir: &Path) -> String {
    dir.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into())
}

fn ship(
    run_dir: &Path,
    name: &str,
    what: &str,
    output: &Path,
    keep_checkpoint: bool,
    machine: Option<String>,
) -> Result<()> {
    use train::ship;
    let machine = machine.unwrap_or_else(|| {
        let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
        format!("{cores} cores, CPU only")
    });
    let m = ship::manifest(run_dir, name, what, &machine)?;
    std::fs::create_dir_all(output).with_context(|| format!("creating {}", output.display()))?;
    let copy = |from: &Path, to: &Path| -> Result<()> {
        std::fs::copy(from, to)
            .with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
        println!("wrote {}", to.display());
        Ok(())
    };
    copy(
        &run_dir.join("policy.safetensors"),
        &output.join(&m.weights),
    )?;
    if let Some(f) = &m.force_estimator {
        copy(
            &run_dir.join("force_estimator.safetensors"),
            &output.join(f),
        )?;
    }
    let text = serde_json::to_string_pretty(&m)?;
    let mpath = output.join(format!("{name}.json"));
    std::fs::write(&mpath, &text).with_context(|| format!("writing {}", mpath.display()))?;
    println!("wrote {} ({} commands)", mpath.display(), m.commands.len());
    if keep_checkpoint {
        let ck = ship::newest_checkpoint(run_dir)?
            .with_context(|| format!("{}: no checkpoints", run_dir.display()))?;
        let info_path = ck.with_extension("json");
        let info: serde_json::Value = std::fs::read_to_string(&info_path)
            .map_err(anyhow::Error::from)
            .and_then(|t| Ok(serde_json::from_str(&t)?))
            .with_context(|| format!("{}", info_path.display()))?;
        let at = info["iteration"].as_u64().unwrap_or(0);
        let final_it = m.final_metrics["iteration"].as_u64().map_or(0, |i| i + 1);
        anyhow::ensure!(
            at == final_it,
            "{}: the newest checkpoint is iteration {at}, the run ended at {final_it}: its manifest would not describe it",
            ck.display()
        );
        let run = dir_name(run_dir);
        let dir = output.join(format!("{name}-checkpoints"));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let stem = format!("{run}-iter_{at:06}");
        let kept = dir.join(format!("{stem}.safetensors"));
        copy(&ck, &kept)?;
        copy(&info_path, &dir.join(format!("{stem}.json")))?;
        let km = ship::checkpoint_manifest_path(&kept);
        std::fs::write(&km, &text).with_context(|| format!("writing {}", km.display()))?;
        println!("wrote {}", km.display());
        // Every run's CSVs, so the kept history's curves go back as far as its commands.
        for chain_run in ship::chain_runs(run_dir)? {
            let chain_name = dir_name(&chain_run);
            for csv in ["progress.csv", "dagger.csv"] {
                let from = chain_run.join(csv);
                if from.exists() {
                    copy(&from, &dir.join(format!("{chain_name}-{csv}")))?;
                }
            }
        }
    }
    Ok(())
}
