//! The warm start's parts: the expert drives the training environment through `step_with`
//! and walks, its labels are what the student learns, and DAgger lowers the student's
//! imitation error on states it has not trained on.

use std::path::Path;

use candle_core::Device;
use robot_model::RobotModel;
use train::dagger::{
    expert_env, imitation_loss, rollout, warm_start, DaggerConfig, ExpertDrive, ExpertSettings,
};
use train::policy_env::PolicyEnvConfig;
use train::ppo::ActorCritic;

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

#[test]
fn the_expert_walks_the_training_environment_and_labels_every_step() {
    let model = a1();
    let net = ActorCritic::new(1, 1.0, &Device::Cpu).unwrap();
    let env = expert_env(PolicyEnvConfig::default());
    assert!(!env.pushes.enabled && env.command.vy_m_s == [-0.3, 0.3]);
    let physics_rate = ExpertSettings {
        follow_contacts: true,
        ..ExpertSettings::physics_rate()
    };
    assert_eq!(physics_rate.drive, ExpertDrive::PhysicsRate);
    let held = ExpertSettings::default();
    assert_eq!(held.drive, ExpertDrive::HeldLabel);
    let mut held_tracking = 0.0;
    for expert in [physics_rate, held] {
        let (samples, stats) = rollout(&model, &net, env, 4, 250, 1.0, 3, 2, &expert).unwrap();
        eprintln!("{:?}: {stats:?}", expert.drive);
        assert_eq!(samples.len(), 1000);
        assert_eq!(stats.expert_share, 1.0);
        // Through the held interface the expert is not fall-free: 1 fall in these 20 s
        // (3/min; 0 in 64 s on other seeds, see `ExpertSettings`). At its own rate, none.
        let allowed = if expert.drive == ExpertDrive::HeldLabel {
            1
        } else {
            0
        };
        assert!(
            stats.falls <= allowed,
            "the model-based controller fell: {stats:?}"
        );
        assert!(stats.tracking_error_m_s < 0.2, "{stats:?}");
        held_tracking = stats.tracking_error_m_s;
    }
    // The untrained student alone does not walk.
    let (_, student) = rollout(&model, &net, env, 4, 250, 0.0, 3, 2, &held).unwrap();
    assert!(student.falls > 0 || student.tracking_error_m_s > 2.0 * held_tracking);
}

#[test]
fn dagger_lowers_the_imitation_error_on_held_out_states() {
    let model = a1();
    let net = ActorCritic::new(2, 1.0, &Device::Cpu).unwrap();
    let env = expert_env(PolicyEnvConfig::default());
    let (held_out, _) = rollout(
        &model,
        &net,
        env,
        4,
        100,
        1.0,
        99,
        2,
        &ExpertSettings::default(),
    )
    .unwrap();
    let before = imitation_loss(&net, &held_out).unwrap();
    let cfg = DaggerConfig {
        iterations: 2,
        envs: 4,
        steps_per_env: 100,
        epochs: 4,
        batch: 128,
        ..DaggerConfig::default()
    };
    let (stats, gathered) =
        warm_start(&model, &net, PolicyEnvConfig::default(), &cfg, |_| {}).unwrap();
    let after = imitation_loss(&net, &held_out).unwrap();
    eprintln!("imitation MSE on held-out expert states: {before:.3} -> {after:.3}");
    assert_eq!(stats.len(), 2);
    assert_eq!(gathered.len(), 2 * 4 * 100, "every visited state kept");
    assert!((stats[1].beta - 0.7).abs() < 1e-12);
    assert!(after < 0.7 * before, "{before} -> {after}");
}

/// The largest |label of step t - previous action in the observation of step t+1| within
/// each env's run of a rollout (rows are time-major, `envs` a step): what the held expert
/// executed against what it labelled.
fn largest_executed_minus_label(samples: &train::dagger::Samples, envs: usize) -> f32 {
    let (obs, lab) = (samples.observations(), samples.labels());
    let steps = samples.len() / envs;
    let mut worst = 0.0f32;
    for t in 0..steps - 1 {
        for e in 0..envs {
            let (now, next) = (t * envs + e, (t + 1) * envs + e);
            // Episode boundaries reset the previous action: skip them.
            if obs[next * 48 + 30..next * 48 + 42]
                .iter()
                .all(|v| *v == 0.0)
            {
                continue;
            }
            for j in 0..12 {
                worst = worst.max((lab[now * 12 + j] - obs[next * 48 + 30 + j]).abs());
            }
        }
    }
    worst
}

#[test]
fn drive_noise_moves_the_executed_actions_and_leaves_the_labels_clean() {
    let model = a1();
    let net = ActorCritic::new(1, 1.0, &Device::Cpu).unwrap();
    let env = expert_env(PolicyEnvConfig::default());
    let clean = ExpertSettings::default();
    let noisy = ExpertSettings {
        drive_noise_std: 0.3,
        ..clean
    };
    let (a, sa) = rollout(&model, &net, env, 2, 100, 1.0, 4, 2, &clean).unwrap();
    let (b, sb) = rollout(&model, &net, env, 2, 100, 1.0, 4, 2, &noisy).unwrap();
    eprintln!("clean {sa:?}\nnoisy {sb:?}");
    // Without noise the held expert executes exactly its label; with it, the executed
    // action (the next observation's previous action) departs by up to a few std.
    let (da, db) = (
        largest_executed_minus_label(&a, 2),
        largest_executed_minus_label(&b, 2),
    );
    assert!(da < 1e-4, "clean: executed differs from label by {da}");
    assert!(db > 0.3, "noisy: executed within {db} of the label");
    // The expert still walks through the noise it is given.
    assert!(sb.falls <= 1 && sb.tracking_error_m_s < 0.25, "{sb:?}");
}

#[test]
fn force_pushes_reach_the_warm_start_and_the_held_expert_falls_less_than_under_overwrites() {
    use train::dagger::warm_start_env;
    use train::policy_env::PushMedium;
    let model = a1();
    let net = ActorCritic::new(1, 1.0, &Device::Cpu).unwrap();
    let plain = warm_start_env(PolicyEnvConfig::default(), &DaggerConfig::default());
    assert!(!plain.pushes.enabled, "no pushes unless asked");
    let pushed = warm_start_env(
        PolicyEnvConfig::default(),
        &DaggerConfig {
            force_pushes: true,
            ..DaggerConfig::default()
        },
    );
    assert!(pushed.pushes.enabled && pushed.pushes.kind == PushMedium::Force);
    assert_eq!(pushed.command, plain.command, "only the pushes differ");
    let held = ExpertSettings::default();
    let (_, calm) = rollout(&model, &net, plain, 4, 250, 1.0, 3, 2, &held).unwrap();
    let (_, shoved) = rollout(&model, &net, pushed, 4, 250, 1.0, 3, 2, &held).unwrap();
    let mut overwritten = pushed;
    overwritten.pushes.kind = PushMedium::VelocityOverwrite;
    let (_, over) = rollout(&model, &net, overwritten, 4, 250, 1.0, 3, 2, &held).unwrap();
    eprintln!("no pushes {calm:?}\nforce pushes {shoved:?}\noverwrites {over:?}");
    // The tugs (up to ~100 N for up to 0.48 s every 3 s) move the trunk off its command...
    assert!(
        shoved.tracking_error_m_s > calm.tracking_error_m_s + 0.03,
        "{calm:?} / {shoved:?}"
    );
    // ... and the held expert falls under them less than under the paper's overwrites of the
    // same draws (measured: 3 falls in these 20 s against 7; 1 without pushes).
    assert!(
        shoved.falls < over.falls && shoved.falls <= 4,
        "{shoved:?} / {over:?}"
    );
}
