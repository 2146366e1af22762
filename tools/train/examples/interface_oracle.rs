//! Can the learned controller's interface (a PD target held for each 20 ms policy step,
//! Kp 20, Kd 0.5) carry the model-based controller's walk at all? The expert drives the robot
//! (a) at the physics rate, as it does on the robot, and (b) through the policy interface: at
//! each policy step's first physics step its command becomes the equivalent action
//! (`equivalent_action`), held as the policy's PD target for the whole step. Prints falls per
//! simulated minute and the planar tracking error for a fixed command.
//! Also the step-to-step change of the held label (mean squared, action units) and the
//! yaw-rate error. VX < 0 draws commands from the expert's whole range. The expert's
//! settings from the environment: PERIOD (trot period, s), GAIN (factor on the roll and
//! pitch loops), YAW (on the yaw loop; GAIN if unset), SWING (on the swing legs' gains).
//!   cargo run --release -p train --example interface_oracle -- [VX] [ENVS] [STEPS]

use std::path::Path;

use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use neural_net::observation::action_to_low_cmd;
use neural_net::observation::equivalent_action;
use robot_model::RobotModel;
use train::dagger::{expert_env, ExpertSettings};
use train::policy_env::{PolicyEnv, PolicyEnvConfig};

#[derive(Clone, Copy, Debug)]
enum Mode {
    PhysicsRate,
    HeldFirst,
    HeldMean,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let vx: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let envs: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(8);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(250);
    let model = RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .expect("config/robots/a1.urdf");
    let mut cfg = expert_env(PolicyEnvConfig::default());
    // VX < 0: the expert's whole command range.
    if vx >= 0.0 {
        cfg.command.vx_m_s = [vx, vx];
        cfg.command.vy_m_s = [0.0, 0.0];
        cfg.command.wz_rad_s = [0.0, 0.0];
    }
    let env_f = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    // The same scaling as DAgger's expert (its defaults differ: 1 here, the run's own settings).
    let g = env_f("GAIN", 1.0);
    let mb = ExpertSettings {
        gait_period_s: env_f("PERIOD", ModelBasedConfig::default().gait_period_s),
        orientation_gain_scale: g,
        yaw_gain_scale: env_f("YAW", g),
        swing_gain_scale: env_f("SWING", 1.0),
        ..ExpertSettings::physics_rate()
    }
    .controller_config();
    for mode in [Mode::PhysicsRate, Mode::HeldFirst, Mode::HeldMean] {
        let (mut falls, mut track, mut n, mut jump, mut yaw_err) =
            (0usize, 0.0f64, 0usize, 0.0f64, 0.0f64);
        for e in 0..envs {
            let mut env = PolicyEnv::new(&model, cfg, 1000 + e as u64);
            let mut expert = ModelBased::new(&model, mb);
            let default_pose = model.default_pose;
            let mut prev_mean: Option<[f32; 12]> = None;
            for _ in 0..steps {
                let command = env.command;
                let dt = env.physics_dt_s();
                let mut held: Option<ipc_types::LowCmd> = None;
                let sum = std::cell::Cell::new([0.0f32; 12]);
                let first_of_prev = prev_mean;
                let mut control = |st: &ipc_types::LowState| {
                    let c = expert.step(st, &command, None, dt);
                    let mut acc = sum.get();
                    for (a, b) in acc.iter_mut().zip(equivalent_action(&c, st, &default_pose)) {
                        *a += b;
                    }
                    sum.set(acc);
                    match mode {
                        Mode::PhysicsRate => c,
                        Mode::HeldFirst => *held.get_or_insert_with(|| {
                            action_to_low_cmd(
                                &equivalent_action(&c, st, &default_pose),
                                &default_pose,
                            )
                        }),
                        Mode::HeldMean => *held.get_or_insert_with(|| match first_of_prev {
                            Some(a) => action_to_low_cmd(&a, &default_pose),
                            None => action_to_low_cmd(
                                &equivalent_action(&c, st, &default_pose),
                                &default_pose,
                            ),
                        }),
                    }
                };
                let mut mean = [0.0f32; 12];
                let s = env.step_with(&mut control, |k| {
                    mean = sum.get().map(|x| x / k as f32);
                    mean
                });
                if let Some(p) = prev_mean {
                    jump += p
                        .iter()
                        .zip(&mean)
                        .map(|(a, b)| ((a - b) as f64).powi(2))
                        .sum::<f64>()
                        / 12.0;
                }
                prev_mean = Some(mean);
                let v = s.velocity_label;
                let c = env.command;
                track += ((c.vx_m_s - v[0]) as f64).hypot((c.vy_m_s - v[1]) as f64);
                yaw_err +=
                    (c.wz_rad_s as f64 - env.robot().base().angular_velocity_world_rad_s.z).abs();
                n += 1;
                if s.terminated {
                    falls += 1;
                    env = PolicyEnv::new(&model, cfg, 5000 + (e * 100 + falls) as u64);
                    expert = ModelBased::new(&model, mb);
                    prev_mean = None;
                }
            }
        }
        let minutes = n as f64 * cfg.policy_dt_s / 60.0;
        println!(
            "{mode:?}: vx={vx} falls={falls} falls_per_min={:.1} tracking_error_m_s={:.3} label_step_change={:.3} yaw_error_rad_s={:.3}",
            falls as f64 / minutes,
            track / n as f64,
            jump / n as f64,
            yaw_err / n as f64
        );
    }
}
