//! `train policy`'s loop on a tiny budget: it learns something (the velocity estimator's error
//! on held-out states falls),
//! its CSV row is whole, and a checkpoint resumes to exactly the next iteration a run that
//! never stopped computes.

use std::path::Path;

use robot_model::RobotModel;
use train::policy_env::PolicyEnvConfig;
use train::policy_train::{ForceInput, IterationStats, RunSettings, Trainer};
use train::ppo::PpoConfig;

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

fn tiny() -> (PpoConfig, RunSettings) {
    (
        PpoConfig {
            envs: 4,
            steps_per_env: 10,
            iterations: 4,
            epochs: 2,
            minibatches: 2,
            ..PpoConfig::default()
        },
        RunSettings {
            checkpoint_every: 2,
            ..RunSettings::default()
        },
    )
}

/// Everything of an iteration's figures but the time it took.
fn figures(s: &IterationStats) -> Vec<u64> {
    let mut v = vec![
        s.mean_return,
        s.surrogate_loss,
        s.value_loss,
        s.entropy,
        s.velocity_loss,
        s.force_loss,
        s.kl,
        s.learning_rate,
        s.action_std,
        s.tracking_error_m_s,
        s.imitation_loss,
        s.imitation_coef,
        s.symmetry_loss,
    ];
    v.extend(s.terms);
    let mut bits: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
    bits.push(s.episodes as u64);
    bits.push(s.falls as u64);
    bits
}

/// Three iterations of `t`, checkpointed into `dir` at iteration 2: their rows and the
/// checkpoint.
fn three_iterations_checkpointed_at_two(
    t: &mut Trainer,
    dir: &Path,
) -> (Vec<IterationStats>, std::path::PathBuf) {
    let mut rows = Vec::new();
    let mut checkpoint = None;
    for _ in 0..3 {
        rows.push(t.iteration().unwrap());
        if t.iteration == 2 {
            checkpoint = Some(t.save_checkpoint(dir).unwrap());
        }
    }
    (rows, checkpoint.unwrap())
}

/// Imitation data no policy meets by chance: random observations, every label 1.
fn imitation_data(rows: usize) -> (Vec<f32>, Vec<f32>) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let obs = (0..rows * 48)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    (obs, vec![1.0; rows * 12])
}

#[test]
fn a_checkpoint_resumes_to_the_same_next_iteration() {
    resumes_exactly(None);
}

#[test]
fn a_run_with_an_imitation_term_resumes_exactly_and_the_term_pulls_the_actor() {
    resumes_exactly(Some(imitation_data(64)));
}

fn resumes_exactly(imitation: Option<(Vec<f32>, Vec<f32>)>) {
    let model = a1();
    let (ppo, mut settings) = tiny();
    if imitation.is_some() {
        settings.imitation_coef = 50.0;
        settings.imitation_decay = 0.9;
    }
    let env = PolicyEnvConfig::default();
    let dir = std::env::temp_dir().join(format!(
        "seeing-eye-resume-{}-{}",
        std::process::id(),
        imitation.is_some()
    ));
    let _ = std::fs::remove_dir_all(&dir);

    let mut straight = Trainer::new(&model, env, ppo, settings).unwrap();
    if let Some((o, l)) = &imitation {
        straight.set_imitation(o, l).unwrap();
    }
    let (rows, checkpoint) = three_iterations_checkpointed_at_two(&mut straight, &dir);

    // A new process: fresh networks from another seed's draw would differ, so the resumed
    // trainer must take everything from the file.
    let mut resumed = Trainer::new(&model, env, ppo, settings).unwrap();
    resumed.load_checkpoint(&checkpoint).unwrap();
    assert_eq!(resumed.iteration, 2);
    let again = resumed.iteration().unwrap();
    assert_eq!(again.iteration, 2);
    assert_eq!(
        figures(&again),
        figures(&rows[2]),
        "resumed {again:?}\nstraight {:?}",
        rows[2]
    );
    // And the weights after it: the policy files are the same bytes.
    let (a, b) = (dir.join("a.safetensors"), dir.join("b.safetensors"));
    straight.save_policy(&a).unwrap();
    resumed.save_policy(&b).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    if imitation.is_some() {
        // The term is in the loss (its error and weight are in the CSV) and pulls the actor
        // towards the labels, iteration after iteration.
        assert!(
            (rows[0].imitation_coef - 50.0).abs() < 1e-9,
            "{:?}",
            rows[0]
        );
        assert!((again.imitation_coef - 50.0 * 0.81).abs() < 1e-9);
        assert!(
            again.imitation_loss < 0.8 * rows[0].imitation_loss,
            "imitation error {} -> {}",
            rows[0].imitation_loss,
            again.imitation_loss
        );
        // A run with the term cannot resume from a checkpoint without its data.
        let mut bare = Trainer::new(&model, env, ppo, settings).unwrap();
        bare.iteration().unwrap();
        bare.iteration().unwrap();
        let plain = bare.save_checkpoint(&dir.join("plain")).unwrap();
        let mut wanting = Trainer::new(&model, env, ppo, settings).unwrap();
        let err = wanting.load_checkpoint(&plain).unwrap_err().to_string();
        assert!(err.contains("no imitation data"), "{err}");
    } else {
        assert!(rows[0].imitation_loss.is_nan() && rows[0].imitation_coef == 0.0);
    }

    // A checkpoint with other settings is refused, naming what differs.
    let mut other = Trainer::new(
        &model,
        env,
        ppo,
        RunSettings {
            force_input: ForceInput::Zero,
            ..settings
        },
    )
    .unwrap();
    let err = other.load_checkpoint(&checkpoint).unwrap_err().to_string();
    assert!(
        err.contains("force_input: checkpoint \"estimate\", this run \"zero\""),
        "{err}"
    );
    assert!(!err.contains("seed"), "only what differs is named: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_force_replay_ring_fills_to_its_size_travels_in_the_checkpoint_and_resumes_exactly() {
    let model = a1();
    let (mut ppo, mut settings) = tiny();
    ppo.steps_per_env = 30;
    settings.force_replay_windows = 40;
    // Tugs every 0.1 s, so that 30-step rollouts hold labelled windows.
    let mut env = PolicyEnvConfig::default();
    env.pushes.tug_interval_s = 0.1;
    env.pushes.tug_hold_steps = [3, 4];
    let dir = std::env::temp_dir().join(format!("seeing-eye-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut straight = Trainer::new(&model, env, ppo, settings).unwrap();
    let (rows, checkpoint) = three_iterations_checkpointed_at_two(&mut straight, &dir);
    assert!(rows.iter().all(|r| r.force_loss.is_finite()), "{rows:?}");
    let map = candle_core::safetensors::load(&checkpoint, &candle_core::Device::Cpu).unwrap();
    assert_eq!(map["force_replay.labels"].dims(), &[40, 3]);
    assert_eq!(map["force_replay.windows"].dims(), &[40, 25 * 42]);
    let from_checkpoint = || {
        let mut t = Trainer::new(&model, env, ppo, settings).unwrap();
        t.load_checkpoint(&checkpoint).unwrap();
        t
    };
    let mut resumed = from_checkpoint();
    let again = resumed.iteration().unwrap();
    assert_eq!(
        figures(&again),
        figures(&rows[2]),
        "resumed {again:?}\nstraight {:?}",
        rows[2]
    );
    // Without the ring the third iteration's estimator trains on other minibatches.
    let mut ringless = from_checkpoint();
    ringless.set_force_replay(0);
    assert_ne!(ringless.iteration().unwrap().force_loss, rows[2].force_loss);
    // More minibatches from the ring: another estimator after the iteration.
    let mut busier = from_checkpoint();
    busier.set_force_replay_batches(8);
    assert_ne!(busier.iteration().unwrap().force_loss, rows[2].force_loss);
    // A fresh estimator: zero output (so the force input is zero again), other weights.
    let mut afresh = from_checkpoint();
    afresh.reinit_force_estimator(99).unwrap();
    let (before, after) = (
        dir.join("before.safetensors"),
        dir.join("after.safetensors"),
    );
    resumed.save_force_estimator(&before).unwrap();
    afresh.save_force_estimator(&after).unwrap();
    let after_map = candle_core::safetensors::load(&after, &candle_core::Device::Cpu).unwrap();
    let head: Vec<f32> = after_map["head.weight"]
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    assert!(head.iter().all(|v| *v == 0.0));
    assert_ne!(
        std::fs::read(&before).unwrap(),
        std::fs::read(&after).unwrap()
    );
    assert!(afresh.iteration().unwrap().force_loss.is_finite());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn clean_environments_walk_without_the_action_noise() {
    let model = a1();
    // The rollout's figures of a first iteration at two action noises: the same when every
    // environment is clean, not when none is.
    let rollout = |clean: usize, std: f64| {
        let (mut ppo, mut settings) = tiny();
        ppo.init_action_std = std;
        settings.force_clean_envs = clean;
        let mut t = Trainer::new(&model, PolicyEnvConfig::default(), ppo, settings).unwrap();
        let s = t.iteration().unwrap();
        let mut v = vec![s.mean_return, s.tracking_error_m_s, s.mean_episode_s];
        v.extend(s.terms);
        (v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), s.falls)
    };
    assert_eq!(rollout(4, 0.2), rollout(4, 1.0));
    assert_ne!(rollout(0, 0.2), rollout(0, 1.0));
    // Some clean, some exploring: the exploring ones still feel the noise.
    assert_ne!(rollout(2, 0.2), rollout(2, 1.0));
}

#[test]
fn the_velocity_estimator_learns_and_the_csv_row_is_whole() {
    let model = a1();
    let (mut ppo, settings) = tiny();
    ppo.envs = 6;
    ppo.steps_per_env = 25;
    // Little action noise and no pushes: the untrained policy's robot stays up long enough
    // for its velocities to be worth learning (with the paper's noise it falls in 0.2 s).
    ppo.init_action_std = 0.05;
    let env = train::dagger::expert_env(PolicyEnvConfig::default());
    let mut t = Trainer::new(&model, env, ppo, settings).unwrap();
    // Held-out states like the ones PPO gathers: this untrained policy's, other seeds.
    let (held_out, _) = train::dagger::rollout(
        &model,
        &t.net,
        env,
        6,
        50,
        0.0,
        77,
        2,
        &train::dagger::ExpertSettings::default(),
    )
    .unwrap();
    let before = train::dagger::velocity_loss(&t.net, &held_out).unwrap();
    let mut last = None;
    for _ in 0..6 {
        last = Some(t.iteration().unwrap());
    }
    let last = last.unwrap();
    let after = train::dagger::velocity_loss(&t.net, &held_out).unwrap();
    eprintln!("velocity estimator MSE on held-out states: {before:.4} -> {after:.4}");
    assert!(after < 0.8 * before, "did not learn: {before} -> {after}");
    assert!(last.value_loss.is_finite() && last.kl.is_finite() && last.kl >= 0.0);
    let header = IterationStats::csv_header();
    let row = last.csv_row();
    assert_eq!(header.split(',').count(), row.split(',').count());
    assert!(header.contains("term_feet_air_time") && header.contains("kl"));
}

#[test]
fn a_resume_that_retunes_the_imitation_term_weighs_it_anew_and_its_run_resumes_exactly() {
    let model = a1();
    let (ppo, mut settings) = tiny();
    settings.imitation_coef = 50.0;
    settings.imitation_decay = 0.9;
    let (o, l) = imitation_data(64);
    let env = PolicyEnvConfig::default();
    let dir = std::env::temp_dir().join(format!("seeing-eye-retune-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut first = Trainer::new(&model, env, ppo, settings).unwrap();
    first.set_imitation(&o, &l).unwrap();
    first.iteration().unwrap();
    first.iteration().unwrap();
    let at_two = first.save_checkpoint(&dir.join("a")).unwrap();

    let retuned_settings = RunSettings {
        imitation_coef: 5.0,
        imitation_decay: 0.5,
        ..settings
    };
    // A plain resume refuses other imitation settings, naming them.
    let mut plain = Trainer::new(&model, env, ppo, retuned_settings).unwrap();
    let err = plain.load_checkpoint(&at_two).unwrap_err().to_string();
    assert!(
        err.contains("imitation_coef: checkpoint 50.0, this run 5.0"),
        "{err}"
    );

    // Retuned, the new weight counts from the checkpoint's iteration: 5, then 5 x 0.5.
    let mut retuned = Trainer::new(&model, env, ppo, retuned_settings).unwrap();
    retuned.load_checkpoint_retuning_imitation(&at_two).unwrap();
    let rows: Vec<IterationStats> = (0..2).map(|_| retuned.iteration().unwrap()).collect();
    assert!(
        (rows[0].imitation_coef - 5.0).abs() < 1e-12,
        "{:?}",
        rows[0]
    );
    assert!(
        (rows[1].imitation_coef - 2.5).abs() < 1e-12,
        "{:?}",
        rows[1]
    );
    assert!(rows[0].imitation_loss.is_finite());
    let at_four = retuned.save_checkpoint(&dir.join("b")).unwrap();
    let next = retuned.iteration().unwrap();

    // The retuned run's checkpoint resumes exactly with the new values and no flag.
    let mut again = Trainer::new(&model, env, ppo, retuned_settings).unwrap();
    again.load_checkpoint(&at_four).unwrap();
    let resumed = again.iteration().unwrap();
    assert!((resumed.imitation_coef - 1.25).abs() < 1e-12);
    assert_eq!(figures(&resumed), figures(&next));

    // Retuning to no term at all switches it off.
    let mut off = Trainer::new(
        &model,
        env,
        ppo,
        RunSettings {
            imitation_coef: 0.0,
            ..settings
        },
    )
    .unwrap();
    off.load_checkpoint_retuning_imitation(&at_two).unwrap();
    let row = off.iteration().unwrap();
    assert!(
        row.imitation_coef == 0.0 && row.imitation_loss.is_nan(),
        "{row:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoints_weights_are_the_files_the_run_would_have_written_there() {
    let model = a1();
    let (ppo, settings) = tiny();
    let env = PolicyEnvConfig::default();
    let dir = std::env::temp_dir().join(format!("seeing-eye-ckweights-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Trainer::new(&model, env, ppo, settings).unwrap();
    t.iteration().unwrap();
    t.iteration().unwrap();
    let checkpoint = t.save_checkpoint(&dir).unwrap();
    t.save_policy(&dir.join("run_policy.safetensors")).unwrap();
    t.save_force_estimator(&dir.join("run_force.safetensors"))
        .unwrap();
    let (policy, force) = (
        dir.join("policy.safetensors"),
        dir.join("force.safetensors"),
    );
    let (np, nf) = train::policy_train::checkpoint_weights(&checkpoint, &policy, &force).unwrap();
    assert!(np > 0 && nf > 0);
    let cpu = candle_core::Device::Cpu;
    for (ours, run) in [
        (&policy, dir.join("run_policy.safetensors")),
        (&force, dir.join("run_force.safetensors")),
    ] {
        let a = candle_core::safetensors::load(ours, &cpu).unwrap();
        let b = candle_core::safetensors::load(&run, &cpu).unwrap();
        let mut names: Vec<_> = a.keys().collect();
        names.sort();
        let mut expected: Vec<_> = b.keys().collect();
        expected.sort();
        assert_eq!(names, expected);
        for n in names {
            let (x, y) = (
                a[n].flatten_all().unwrap().to_vec1::<f32>().unwrap(),
                b[n].flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            );
            assert_eq!(x, y, "{n}");
        }
    }
    // The run's files load as the locomotion process loads them.
    locomotion::policy::LearnedPolicy::from_safetensors(
        &std::fs::read(&policy).unwrap(),
        model.default_pose,
    )
    .unwrap();
    // A policy file is not a checkpoint: the error names the file.
    let err = train::policy_train::checkpoint_weights(&policy, &dir.join("x"), &dir.join("y"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("policy.safetensors") && err.contains("not a `train policy` checkpoint"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resume_into_its_own_run_drops_the_csv_rows_past_the_checkpoint() {
    let dir = std::env::temp_dir().join(format!("seeing-eye-csvtrim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("progress.csv");
    let header = IterationStats::csv_header();
    let rows: String = (0..6)
        .map(|i| {
            IterationStats {
                iteration: i,
                ..Default::default()
            }
            .csv_row()
                + "\n"
        })
        .collect();
    std::fs::write(&path, format!("{header}\n{rows}")).unwrap();
    let dropped = train::policy_train::truncate_progress_csv(&path, 4).unwrap();
    assert_eq!(dropped, 2);
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], header);
    let iterations: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(iterations, ["0", "1", "2", "3"]);
    // Nothing past the checkpoint: the file is left as it is; no file: nothing to drop.
    assert_eq!(
        train::policy_train::truncate_progress_csv(&path, 4).unwrap(),
        0
    );
    assert_eq!(
        train::policy_train::truncate_progress_csv(&dir.join("none.csv"), 0).unwrap(),
        0
    );
    // An older run's file (a header without the columns added since): the header becomes
    // today's and its rows NaN there, so the rows a resume appends line up.
    let old_header = header.rsplit_once(',').unwrap().0;
    let old_row = |i: usize| {
        IterationStats {
            iteration: i,
            ..Default::default()
        }
        .csv_row()
        .rsplit_once(',')
        .unwrap()
        .0
        .to_string()
    };
    std::fs::write(
        &path,
        format!("{old_header}\n{}\n{}\n", old_row(0), old_row(1)),
    )
    .unwrap();
    assert_eq!(
        train::policy_train::truncate_progress_csv(&path, 1).unwrap(),
        1
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0], header);
    assert_eq!(lines[1], format!("{},NaN", old_row(0)));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_reward_table_set_on_a_resume_travels_in_its_checkpoints() {
    let model = a1();
    let (ppo, settings) = tiny();
    let env = PolicyEnvConfig::default();
    let dir = std::env::temp_dir().join(format!("seeing-eye-rewards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let tight: train::policy_env::RewardConfig = stack_config::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/train/rewards-tight-tracking.toml"),
    )
    .unwrap();
    assert_ne!(tight, env.rewards, "the table changes the paper's reward");
    let mut t = Trainer::new(&model, env, ppo, settings).unwrap();
    t.set_rewards(tight);
    t.iteration().unwrap();
    t.iteration().unwrap();
    let checkpoint = t.save_checkpoint(&dir).unwrap();
    let mut resumed = Trainer::new(&model, env, ppo, settings).unwrap();
    resumed.load_checkpoint(&checkpoint).unwrap();
    assert_eq!(resumed.env_config.rewards, tight);
    assert_eq!(
        resumed.env_config.command, env.command,
        "the rest is the run's"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// How far the actor (the policy file, through the run-time network) is from mirror
/// symmetry: the mean squared gap between its action on mirrored observations and the mirror
/// of its action, over fixed random observations.
fn asymmetry(policy: &Path) -> f64 {
    use locomotion::policy::LearnedPolicy;
    use neural_net::observation::mirror_action;
    use neural_net::observation::mirror_observation;
    use rand::{Rng, SeedableRng};
    let bytes = std::fs::read(policy).unwrap();
    let p = LearnedPolicy::from_safetensors(&bytes, a1().default_pose).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut sum = 0.0;
    for _ in 0..200 {
        let o: [f32; 48] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let a: [f32; 12] = p.actor.forward(&o).try_into().unwrap();
        let on_mirror = p.actor.forward(&mirror_observation(&o));
        sum += on_mirror
            .iter()
            .zip(mirror_action(&a))
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum::<f64>()
            / 12.0;
    }
    sum / 200.0
}

#[test]
fn a_symmetry_term_pulls_the_actor_towards_its_mirror_and_resumes_exactly() {
    let model = a1();
    let (ppo, settings) = tiny();
    let env = PolicyEnvConfig::default();
    let dir = std::env::temp_dir().join(format!("seeing-eye-symmetry-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut plain = Trainer::new(&model, env, ppo, settings).unwrap();
    let symmetric_settings = RunSettings {
        symmetry_coef: 200.0,
        ..settings
    };
    let mut symmetric = Trainer::new(&model, env, ppo, symmetric_settings).unwrap();
    let fresh = dir.join("fresh.safetensors");
    symmetric.save_policy(&fresh).unwrap();
    let (rows, checkpoint) = three_iterations_checkpointed_at_two(&mut symmetric, &dir);
    for _ in 0..3 {
        assert!(plain.iteration().unwrap().symmetry_loss.is_nan());
    }
    assert!(rows.iter().all(|r| r.symmetry_loss.is_finite()), "{rows:?}");
    let (a, b) = (dir.join("plain.safetensors"), dir.join("sym.safetensors"));
    plain.save_policy(&a).unwrap();
    symmetric.save_policy(&b).unwrap();
    let (before, without, with) = (asymmetry(&fresh), asymmetry(&a), asymmetry(&b));
    eprintln!("asymmetry: fresh {before:.3e}, PPO alone {without:.3e}, with the term {with:.3e}");
    assert!(
        with < 0.5 * before && with < 0.5 * without,
        "asymmetry: fresh {before:.3e}, after PPO alone {without:.3e}, with the term {with:.3e}"
    );
    // The weight travels in the checkpoint: a trainer made without it resumes with it.
    let mut resumed = Trainer::new(&model, env, ppo, settings).unwrap();
    resumed.load_checkpoint(&checkpoint).unwrap();
    assert_eq!(resumed.settings.symmetry_coef, 200.0);
    let again = resumed.iteration().unwrap();
    assert_eq!(figures(&again), figures(&rows[2]));
    let _ = std::fs::remove_dir_all(&dir);
}
