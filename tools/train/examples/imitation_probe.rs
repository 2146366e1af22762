//! What limits imitation of the model-based controller: behaviour cloning (the expert always
//! drives) into the learned controller's network, then the fit on held-out expert states
//! against the labels' own spread and a "repeat the last action" baseline, and the student
//! driving alone. EXPERT_DRIVE=physics-rate for the 500 Hz expert, FOLLOW=1 for its clock
//! following the student's feet, EPOCHS=N for the passes per iteration, NOISE=STD for noise
//! on the actions the held expert drives with (DART), FORCE_PUSHES=1 for the push schedules
//! as forces in the warm start (`DaggerConfig::force_pushes`). The network is kept in
//! /tmp/imitation_probe.safetensors; ITERATIONS 0 then traces it step by step at 0.5 m/s
//! (height, roll, pitch, and its action against the step's mean label of the same expert).
//!   cargo run --release -p train --example imitation_probe -- [ITERATIONS] [BETA_DECAY]

use std::path::Path;

use candle_core::Device;
use robot_model::RobotModel;
use train::dagger::{
    expert_env, imitation_loss, rollout, warm_start, DaggerConfig, ExpertDrive, ExpertSettings,
    Samples,
};
use train::policy_env::PolicyEnvConfig;
use train::ppo::ActorCritic;

fn spread(s: &Samples) -> (f64, f64) {
    let (lab, obs) = (s.labels(), s.observations());
    let n = s.len();
    let mut var = 0.0;
    for j in 0..12 {
        let m: f64 = (0..n).map(|i| lab[i * 12 + j] as f64).sum::<f64>() / n as f64;
        var += (0..n)
            .map(|i| (lab[i * 12 + j] as f64 - m).powi(2))
            .sum::<f64>()
            / n as f64;
    }
    let persist: f64 = (0..n)
        .map(|i| {
            (0..12)
                .map(|j| (lab[i * 12 + j] as f64 - obs[i * 48 + 30 + j] as f64).powi(2))
                .sum::<f64>()
        })
        .sum::<f64>()
        / (n * 12) as f64;
    (var / 12.0, persist)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let iterations: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(12);
    let decay: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let model = RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )?;
    let env = PolicyEnvConfig::default();
    let drive = match std::env::var("EXPERT_DRIVE").as_deref() {
        Ok("physics-rate") => ExpertDrive::PhysicsRate,
        _ => ExpertDrive::HeldLabel,
    };
    let expert = ExpertSettings {
        follow_contacts: std::env::var("FOLLOW").is_ok(),
        drive_noise_std: std::env::var("NOISE")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0),
        ..ExpertSettings::for_drive(drive)
    };
    let net = ActorCritic::new(1, 1.0, &Device::Cpu)?;
    let saved = Path::new("/tmp/imitation_probe.safetensors");
    if saved.exists() && iterations == 0 {
        let mut vm = net.varmap.clone();
        vm.load(saved)?;
        trace(&model, &net, expert_env(env), &expert)?;
        return Ok(());
    }
    let epochs: usize = std::env::var("EPOCHS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4);
    let cfg = DaggerConfig {
        iterations,
        expert,
        epochs,
        beta_decay: decay,
        force_pushes: std::env::var("FORCE_PUSHES").is_ok(),
        ..DaggerConfig::default()
    };
    let t = std::time::Instant::now();
    warm_start(&model, &net, env, &cfg, |s| {
        println!(
            "it {:2} beta {:.3} samples {} train mse {:.4} | falls {} tracking {:.3} ({:.0} s)",
            s.iteration,
            s.beta,
            s.samples,
            s.actor_loss,
            s.rollout.falls,
            s.rollout.tracking_error_m_s,
            t.elapsed().as_secs_f64()
        )
    })?;
    net.varmap.save(saved)?;
    let e = expert_env(env);
    let (held, _) = rollout(&model, &net, e, 8, 200, 1.0, 4242, 2, &cfg.expert)?;
    let (var, persist) = spread(&held);
    println!(
        "held-out expert states: mse {:.4} | label variance {:.4} | last-action baseline {:.4}",
        imitation_loss(&net, &held)?,
        var,
        persist
    );
    let mut fixed = e;
    fixed.command.vx_m_s = [0.5, 0.5];
    fixed.command.vy_m_s = [0.0, 0.0];
    fixed.command.wz_rad_s = [0.0, 0.0];
    let mut forced = fixed;
    forced.pushes.enabled = true;
    forced.pushes.kind = train::policy_env::PushMedium::Force;
    for (name, c) in [
        ("mixed commands", e),
        ("0.5 m/s forward", fixed),
        ("0.5 m/s, force pushes", forced),
    ] {
        let (own, st) = rollout(&model, &net, c, 8, 250, 0.0, 777, 2, &cfg.expert)?;
        println!(
            "student drives, {name}: mse {:.4} falls/min {:.1} tracking {:.3}",
            imitation_loss(&net, &own)?,
            st.falls_per_min,
            st.tracking_error_m_s
        );
    }
    Ok(())
}

/// One student-driven episode at 0.5 m/s, step by step: height, roll, pitch, how far the
/// student's action is from the label, and how it ended.
fn trace(
    model: &RobotModel,
    net: &ActorCritic,
    mut e: PolicyEnvConfig,
    settings: &ExpertSettings,
) -> anyhow::Result<()> {
    use candle_core::Tensor;
    use locomotion::mpc::ModelBased;
    use locomotion::Controller;
    use neural_net::observation::action_to_low_cmd;
    use neural_net::observation::equivalent_action;
    use neural_net::observation::STATE_LEN;
    use train::policy_env::PolicyEnv;
    e.command.vx_m_s = [0.5, 0.5];
    e.command.vy_m_s = [0.0, 0.0];
    e.command.wz_rad_s = [0.0, 0.0];
    for seed in 0..3u64 {
        let mut env = PolicyEnv::new(model, e, 900 + seed);
        let mut expert = ModelBased::new(model, settings.controller_config());
        let q0 = model.default_pose;
        for k in 0..60 {
            let est = env.estimator_state();
            let v = net
                .velocity_estimator
                .forward(&Tensor::from_vec(
                    est.to_vec(),
                    (1, STATE_LEN),
                    &Device::Cpu,
                )?)?
                .to_vec2::<f32>()?;
            let obs = env.observation([v[0][0], v[0][1], v[0][2]], [0.0; 3]);
            let a: Vec<f32> = net
                .actor
                .forward(&Tensor::from_vec(obs.to_vec(), (1, 48), &Device::Cpu)?)?
                .to_vec2::<f32>()?
                .remove(0);
            let a: [f32; 12] = a.try_into().expect("12");
            let cmd = action_to_low_cmd(&a, &q0);
            let command = env.command;
            let dt = env.physics_dt_s();
            let sum = std::cell::Cell::new([0.0f32; 12]);
            let mut control = |st: &ipc_types::LowState| {
                let c = expert.step(st, &command, None, dt);
                let mut acc = sum.get();
                for (x, y) in acc.iter_mut().zip(equivalent_action(&c, st, &q0)) {
                    *x += y;
                }
                sum.set(acc);
                cmd
            };
            let mut label = [0.0f32; 12];
            let s = env.step_with(&mut control, |n| {
                label = sum.get().map(|x| x / n as f32);
                a
            });
            let b = env.robot().base();
            let (r, p, _) = b.orientation.euler_angles();
            let err: f32 = a
                .iter()
                .zip(&label)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f32>()
                / 12.0;
            let worst = (0..12)
                .max_by(|&i, &j| (a[i] - label[i]).abs().total_cmp(&(a[j] - label[j]).abs()))
                .unwrap_or(0);
            println!(
                "seed {seed} step {k:2}: z {:.3} roll {:+.3} pitch {:+.3} vx {:+.2} mse {:.3} worst joint {worst} a {:+.2} label {:+.2}{}",
                b.position_m.z,
                r,
                p,
                s.velocity_label[0],
                err,
                a[worst],
                label[worst],
                if s.terminated {
                    if env.robot().non_foot_contact() { " END body contact" } else { " END height" }
                } else {
                    ""
                }
            );
            if s.terminated {
                break;
            }
        }
    }
    Ok(())
}
