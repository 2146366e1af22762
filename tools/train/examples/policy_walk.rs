//! A trained policy file through the run-time controller (`LearnedPolicy`, as the locomotion
//! process runs it) in the training environment, no pushes: falls per simulated minute and
//! tracking error at a fixed command and over the expert's command range. Tells whether a
//! policy that the training's stage measurement scores is the one the stack would run.
//!   cargo run --release -p train --example policy_walk -- POLICY.safetensors [ENVS] [STEPS]

use std::path::Path;

use locomotion::policy::LearnedPolicy;
use locomotion::Controller;
use robot_model::RobotModel;
use train::dagger::expert_env;
use train::policy_env::{PolicyEnv, PolicyEnvConfig};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).expect("POLICY.safetensors");
    let envs: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(8);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(250);
    let model = RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )?;
    let bytes = std::fs::read(file)?;
    let mixed = expert_env(PolicyEnvConfig::default());
    let mut fixed = mixed;
    fixed.command.vx_m_s = [0.5, 0.5];
    fixed.command.vy_m_s = [0.0, 0.0];
    fixed.command.wz_rad_s = [0.0, 0.0];
    let mut stand = fixed;
    stand.command.vx_m_s = [0.0, 0.0];
    for (name, cfg) in [
        ("0.5 m/s forward", fixed),
        ("standing", stand),
        ("mixed", mixed),
    ] {
        let (mut falls, mut track, mut n) = (0usize, 0.0f64, 0usize);
        for e in 0..envs {
            let mut env = PolicyEnv::new(&model, cfg, 300 + e as u64);
            let mut policy = LearnedPolicy::from_safetensors(&bytes, model.default_pose)?;
            for _ in 0..steps {
                let command = env.command;
                let dt = env.physics_dt_s();
                let s = env.step_with(&mut |st| policy.step(st, &command, None, dt), |_| [0.0; 12]);
                let v = s.velocity_label;
                track += ((command.vx_m_s - v[0]) as f64).hypot((command.vy_m_s - v[1]) as f64);
                n += 1;
                if s.terminated {
                    falls += 1;
                    env = PolicyEnv::new(&model, cfg, 9000 + (e * 1000 + falls) as u64);
                    policy = LearnedPolicy::from_safetensors(&bytes, model.default_pose)?;
                }
            }
        }
        let minutes = n as f64 * cfg.policy_dt_s / 60.0;
        println!(
            "{name}: falls {falls} ({:.1}/min) tracking error {:.3} m/s over {n} steps",
            falls as f64 / minutes,
            track / n as f64
        );
    }
    Ok(())
}
