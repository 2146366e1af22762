//! The learned controller's environment: its config is the paper's, its observation is the
//! run-time controller's, and its rewards and terminations do what their names say on states
//! whose answer is known (standing still under a zero command; a robot dropped on its back).

use std::path::Path;

use ipc_types::VelocityCommand;
use robot_model::RobotModel;
use train::policy_env::{PolicyEnv, PolicyEnvConfig, RewardTerms};

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

fn still() -> PolicyEnvConfig {
    let mut c = PolicyEnvConfig::default();
    c.pushes.enabled = false;
    c.noise.accel_m_s2 = 0.0;
    c.noise.joint_position_rad = 0.0;
    c.noise.joint_velocity_rad_s = 0.0;
    c.command.vx_m_s = [0.0, 0.0];
    c.command.vy_m_s = [0.0, 0.0];
    c.command.wz_rad_s = [0.0, 0.0];
    c
}

#[test]
fn the_config_file_is_the_paper_and_typos_are_named() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let file: PolicyEnvConfig = stack_config::load(&root.join("config/train/policy.toml")).unwrap();
    assert_eq!(
        file,
        PolicyEnvConfig::default(),
        "config/train/policy.toml spells out the defaults"
    );
    let d = PolicyEnvConfig::default();
    assert_eq!(
        (
            d.rewards.tracking_lin_vel,
            d.rewards.torques,
            d.rewards.dof_pos_limits
        ),
        (1.0, -2e-4, -10.0)
    );
    assert_eq!(
        (d.episode_s, d.min_base_height_m, d.friction),
        (20.0, 0.25, [0.5, 1.25])
    );
    let dir = std::env::temp_dir().join(format!("se-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("p.toml");
    std::fs::write(&bad, "[rewards]\ntorque = -1.0\n").unwrap();
    let e = stack_config::load::<PolicyEnvConfig>(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("p.toml") && e.contains("torque"), "{e}");
    std::fs::write(&bad, "friction = [1.0, 0.5]\n").unwrap();
    let e = stack_config::load::<PolicyEnvConfig>(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("friction"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn standing_still_on_a_zero_command_earns_the_tracking_rewards_and_nothing_ends() {
    let model = a1();
    let mut env = PolicyEnv::new(&model, still(), 3);
    let zero = [0.0f32; 12];
    let dt = env.config.policy_dt_s;
    let mut last = None;
    // 6 s: under Kp 20 the ideal robot sags for its first 4 s or so, the feet sliding apart
    // at a few cm/s (at 2 ms physics as at the training's 5 ms).
    for _ in 0..300 {
        let s = env.step(&zero);
        assert!(!s.terminated, "standing in the default pose is not a fall");
        last = Some(s);
    }
    let s = last.unwrap();
    // Still: both tracking terms near their full value, the action-rate term zero.
    assert!(s.terms.tracking_lin_vel > 0.95 * dt, "{:?}", s.terms);
    assert!(s.terms.tracking_ang_vel > 0.95 * 0.5 * dt, "{:?}", s.terms);
    assert_eq!(s.terms.action_rate, 0.0);
    assert!(s.terms.torques < 0.0, "holding the weight costs torque");
    assert!(s.reward > 0.0);
    assert!(
        s.velocity_label.iter().all(|v| v.abs() < 0.05),
        "{:?}",
        s.velocity_label
    );
    // The observation is the run-time controller's: the command's slots, the joints' offsets
    // from the default pose, the estimates passed in at their scales.
    let o = env.observation([0.5, 0.0, 0.0], [0.0, 0.3, 0.0]);
    assert_eq!(o.len(), 48);
    assert_eq!(&o[0..3], &[0.0, 0.0, 0.0]);
    // Kp 20 holds the weight with the calves about 0.22 rad bent from the default pose.
    assert!(o[6..18].iter().all(|q| q.abs() < 0.3), "{:?}", &o[6..18]);
    assert_eq!(o[42], 1.0);
    assert_eq!(o[46], 0.3);
    // A jerky action costs its rate.
    let s = env.step(&[0.5; 12]);
    let expected = -0.01 * 12.0 * 0.25 * dt;
    assert!(
        (s.terms.action_rate - expected).abs() < 1e-9,
        "{:?}",
        s.terms
    );
    assert_eq!(RewardTerms::NAMES.len(), s.terms.values().len());
}

#[test]
fn a_robot_that_falls_ends_its_episode_and_commands_follow_the_ranges() {
    let model = a1();
    let mut env = PolicyEnv::new(&model, still(), 5);
    // Limp joints (all actions far back): the trunk goes down.
    let limp = [-20.0f32; 12];
    let ended = (0..200).map(|_| env.step(&limp)).position(|s| s.terminated);
    assert!(ended.is_some(), "a collapsed robot must end its episode");

    let mut cfg = PolicyEnvConfig::default();
    cfg.command.vx_m_s = [-1.0, 1.0];
    let mut env = PolicyEnv::new(&model, cfg, 7);
    let cmds: Vec<VelocityCommand> = (0..2000).map(|_| env.sample_command()).collect();
    assert!(cmds
        .iter()
        .all(|c| c.vx_m_s.abs() <= 1.0 && c.wz_rad_s.abs() <= 1.0));
    assert!(cmds
        .iter()
        .all(|c| (c.vx_m_s == 0.0 && c.vy_m_s == 0.0) || c.vx_m_s.hypot(c.vy_m_s) >= 0.1));
    assert!(
        cmds.iter().any(|c| c.vx_m_s == 0.0 && c.vy_m_s == 0.0),
        "small planar commands are zeroed"
    );
    assert!(cmds.iter().any(|c| c.vx_m_s < -0.5) && cmds.iter().any(|c| c.vx_m_s > 0.5));
}

#[test]
fn a_standing_share_of_the_draws_is_a_zero_command() {
    let model = a1();
    let mut cfg = PolicyEnvConfig::default();
    // Ranges that never stand by themselves.
    cfg.command.vx_m_s = [0.5, 1.0];
    cfg.command.wz_rad_s = [0.5, 1.0];
    let still = |c: &VelocityCommand| c.vx_m_s == 0.0 && c.vy_m_s == 0.0 && c.wz_rad_s == 0.0;
    let mut env = PolicyEnv::new(&model, cfg, 3);
    assert!(!(0..1000).any(|_| still(&env.sample_command())));
    cfg.command.standing_share = 0.25;
    let mut env = PolicyEnv::new(&model, cfg, 3);
    let standing = (0..4000).filter(|_| still(&env.sample_command())).count();
    assert!((850..1150).contains(&standing), "{standing} of 4000 stood");
}

#[test]
fn a_single_axis_share_of_the_draws_moves_along_one_axis_only() {
    let model = a1();
    let mut cfg = PolicyEnvConfig::default();
    cfg.command.single_axis_share = 0.3;
    let mut env = PolicyEnv::new(&model, cfg, 5);
    let (mut counts, mut total) = ([0usize; 3], 0usize);
    let mut seen_wz = [false; 2];
    for _ in 0..6000 {
        let c = env.sample_command();
        let moving = [c.vx_m_s != 0.0, c.vy_m_s != 0.0, c.wz_rad_s != 0.0];
        if moving.iter().filter(|m| **m).count() == 1 {
            let axis = moving.iter().position(|m| *m).unwrap();
            counts[axis] += 1;
            total += 1;
            if axis == 2 {
                seen_wz[usize::from(c.wz_rad_s > 0.0)] = true;
            }
        }
    }
    // The paper's draws alone move along one axis in ~0.4% of draws (turning with the planar
    // part zeroed); a 30% share adds 1,800 of 6,000, a third per axis (less the planar
    // draws under 0.1 m/s, which stand: ~10% of each planar axis's).
    assert!((1550..1900).contains(&total), "{total} of 6000 single-axis");
    for (axis, n) in counts.iter().enumerate() {
        assert!((450..750).contains(n), "axis {axis}: {n}");
    }
    assert_eq!(seen_wz, [true, true], "turns both ways");
}

#[test]
fn a_command_table_with_shares_over_one_names_the_field() {
    let dir = std::env::temp_dir().join(format!("command-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("command.toml");
    std::fs::write(&path, "standing_share = 0.5\nsingle_axis_share = 0.7\n").unwrap();
    let err = stack_config::load::<train::policy_env::CommandConfig>(&path)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("single_axis_share") && err.contains("command.toml"),
        "{err}"
    );
    std::fs::write(&path, "single_axis_shar = 0.3\n").unwrap();
    let err = stack_config::load::<train::policy_env::CommandConfig>(&path)
        .unwrap_err()
        .to_string();
    assert!(err.contains("single_axis_shar"), "{err}");
    let table: train::policy_env::CommandConfig = stack_config::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/train/command-single-axis.toml"),
    )
    .unwrap();
    assert_eq!(table.single_axis_share, 0.3);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_reward_table_with_a_bad_kernel_names_the_field_and_the_file() {
    let dir = std::env::temp_dir().join(format!("reward-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rewards.toml");
    for (text, field) in [
        ("tracking_sigma = 0.0\n", "tracking_sigma"),
        ("soft_limit = 1.5\n", "soft_limit"),
        ("tracking_sigm = 0.1\n", "tracking_sigm"),
    ] {
        std::fs::write(&path, text).unwrap();
        let err = stack_config::load::<train::policy_env::RewardConfig>(&path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(field) && err.contains("rewards.toml"),
            "{text}: {err}"
        );
    }
    // Inside the environment's table the field carries its table's name.
    std::fs::write(&path, "[rewards]\ntracking_sigma = -1.0\n").unwrap();
    let err = stack_config::load::<PolicyEnvConfig>(&path)
        .unwrap_err()
        .to_string();
    assert!(err.contains("rewards.tracking_sigma"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn force_pushes_push_the_trunk_with_the_drawn_numbers_and_keep_them_as_labels() {
    use train::policy_env::PushMedium;
    let model = a1();
    let mut cfg = still();
    cfg.pushes.enabled = true;
    cfg.pushes.kind = PushMedium::Force;
    let mut env = PolicyEnv::new(&model, cfg, 11);
    let (mut tug_steps, mut leash_steps) = (0, 0);
    for _ in 0..400 {
        let s = env.step(&[0.0; 12]);
        let f = env.robot().external_force();
        let yaw = env.robot().base().orientation.euler_angles().2;
        if s.force_label.iter().any(|v| *v != 0.0) {
            tug_steps += 1;
            // The label is the drawn push in the yaw frame; the force is it times 100 N (the
            // yaw read here is the step's end, the label's its start: a newton of slack).
            let (c, sn) = (yaw.cos(), yaw.sin());
            let world = [
                c * s.force_label[0] as f64 - sn * s.force_label[1] as f64,
                sn * s.force_label[0] as f64 + c * s.force_label[1] as f64,
                s.force_label[2] as f64,
            ];
            for k in 0..3 {
                assert!(
                    (f[k] - 100.0 * world[k]).abs() < 1.5,
                    "force {f:?} for label {:?}",
                    s.force_label
                );
            }
        } else if f.norm() > 0.0 {
            // Leash pushes: backward 25 N, labelled zero.
            leash_steps += 1;
            assert!((f.norm() - 25.0).abs() < 0.5, "{f:?}");
        }
    }
    assert!(tug_steps >= 12, "8 s hold at least two tugs: {tug_steps}");
    assert!(leash_steps > 0, "leash pushes act as forces too");

    // The paper's overwrites set no force.
    let mut cfg = still();
    cfg.pushes.enabled = true;
    let mut env = PolicyEnv::new(&model, cfg, 11);
    for _ in 0..400 {
        env.step(&[0.0; 12]);
        assert_eq!(env.robot().external_force().norm(), 0.0);
    }

    let dir = std::env::temp_dir().join(format!("se-policy-force-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("p.toml");
    std::fs::write(&bad, "[pushes]\nkind = \"force\"\nnewtons_per_m_s = -1.0\n").unwrap();
    let e = stack_config::load::<PolicyEnvConfig>(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("newtons_per_m_s"), "{e}");
    std::fs::write(&bad, "[pushes]\nkind = \"shove\"\n").unwrap();
    let e = stack_config::load::<PolicyEnvConfig>(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("kind") || e.contains("shove"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Mean forward speed over the last 6 of 8 s of the shipped policy asked for 0.5 m/s, and
/// whether it fell, in the training environment at `physics_dt_s` and `solver_iterations`.
fn shipped_policy_walks(physics_dt_s: f64, solver_iterations: usize) -> (f64, bool) {
    let model = a1();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bytes = std::fs::read(root.join("config/models/policy.safetensors")).unwrap();
    let policy =
        locomotion::policy::LearnedPolicy::from_safetensors(&bytes, model.default_pose).unwrap();
    let mut c = still();
    c.command.vx_m_s = [0.5, 0.5];
    c.physics_dt_s = physics_dt_s;
    c.solver_iterations = solver_iterations;
    let mut env = PolicyEnv::new(&model, c, 3);
    let mut velocity = [0.0; 3];
    let (mut sum, mut n) = (0.0, 0);
    for k in 0..400 {
        let step = train::bench::policy_step(&mut env, &policy, &mut velocity);
        if step.terminated {
            return (f64::NAN, true);
        }
        if k >= 100 {
            sum += step.velocity_label[0] as f64;
            n += 1;
        }
    }
    (sum / n as f64, false)
}

/// Training runs the physics at the paper's 5 ms with one solver iteration, where the stack
/// runs 2 ms with two: the shipped policy (trained at 2 ms) must walk on the training
/// physics as it does on the stack's, or policies trained on it would learn another robot.
#[test]
fn the_shipped_policy_walks_on_the_training_physics_as_on_the_stacks() {
    let (stack_vx, stack_fell) = shipped_policy_walks(0.002, 2);
    let (train_vx, train_fell) = shipped_policy_walks(0.005, 1);
    eprintln!("asked 0.5 m/s: {stack_vx:.3} m/s at 2 ms, 2 iterations; {train_vx:.3} at 5 ms, 1");
    assert!(
        !stack_fell && !train_fell,
        "fell: stack {stack_fell}, training {train_fell}"
    );
    assert!(
        stack_vx > 0.3,
        "the shipped policy walks {stack_vx} m/s on the stack's physics"
    );
    let err = (train_vx - stack_vx).abs() / stack_vx;
    assert!(
        err < 0.10,
        "{train_vx:.3} against {stack_vx:.3} m/s: {:.0}% apart",
        err * 100.0
    );
}

/// `condition = "hard"` draws the robot per episode from the episode's seed: one seed one
/// robot, another seed another; `ideal` is the ideal robot whatever the seed.
#[test]
fn the_hard_condition_draws_a_robot_per_episode() {
    let model = a1();
    let hard = PolicyEnvConfig {
        condition: sim::condition::Condition::Hard,
        ..still()
    };
    let physics =
        |config: PolicyEnvConfig, seed: u64| *PolicyEnv::new(&model, config, seed).robot().config();
    let (a, a_again, b) = (physics(hard, 11), physics(hard, 11), physics(hard, 12));
    assert_eq!(a, a_again);
    assert_ne!(a.payload_kg, b.payload_kg);
    assert_ne!(a.latency_ms, b.latency_ms);
    for p in [a, b] {
        assert!((0.0..=2.0).contains(&p.payload_kg) && (1.0..=5.0).contains(&p.latency_ms));
        assert!((0.85..=1.0).contains(&p.actuator.strength));
        assert_eq!(p.dt_s, hard.physics_dt_s);
        assert_eq!(p.solver_iterations, hard.solver_iterations);
    }
    let ideal = physics(still(), 12);
    assert_eq!((ideal.payload_kg, ideal.latency_ms), (0.0, 0.0));
    assert_eq!(ideal.actuator, sim::ActuatorConfig::IDEAL);
}
