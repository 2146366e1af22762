//! A locomotion process killed mid-trot and started again: the motors hold (the simulation's
//! watchdog, like the hardware bridge's gate) until the new process stands the robot up and
//! walks on. The robot must not fall.

use ipc_types::VelocityCommand;
use locomotion::node::LocomotionNode;

mod common;
use common::{a1, sim_on_empty_floor};

/// Walks at 0.4 m/s, goes silent for `gap_s` (the process dead, the supervisor restarting
/// it), then a fresh node takes over and walks again. Returns (fell, x walked after, the new
/// node's mean forward-velocity estimate and the true mean, from 2 s after the take-over).
fn restart_after(gap_s: f64, kill_at_s: f64) -> (bool, f64, f64, f64) {
    let model = a1();
    let (mut sim, dt) = sim_on_empty_floor(&model);
    let walk = VelocityCommand {
        vx_m_s: 0.4,
        ..Default::default()
    };
    let mut node = LocomotionNode::new(&model);
    let mut fell = false;
    let steps = |s: f64| (s / dt) as usize;
    let mut x_at_restart = 0.0;
    let (mut est, mut truth, mut n) = (0.0, 0.0, 0);
    for i in 0..steps(kill_at_s + gap_s + 8.0) {
        let t = i as f64 * dt;
        let out = sim.step();
        if sim.robot.non_foot_contact() && !fell {
            let b = sim.robot.base();
            let (r, p, _) = b.orientation.euler_angles();
            eprintln!("  fell at {t:.2} s (silent from {kill_at_s:.2} to {:.2}): z {:.3} roll {r:.2} pitch {p:.2}", kill_at_s + gap_s, b.position_m.z);
            fell = true;
        }
        let dead = t >= kill_at_s && t < kill_at_s + gap_s;
        if t >= kill_at_s + gap_s && i == steps(kill_at_s + gap_s) {
            node = LocomotionNode::new(&model);
            x_at_restart = sim.robot.base().position_m.x;
        }
        if dead {
            continue;
        }
        if let Some(s) = out.low_state {
            node.on_command(&walk);
            let cmd = node.step(&s, dt);
            sim.handle_command(&cmd);
            if t > kill_at_s + gap_s + 2.0 {
                let b = sim.robot.base();
                est += node.base_velocity()[0];
                truth += (b.orientation.inverse() * b.linear_velocity_world_m_s).x;
                n += 1;
            }
        }
    }
    let n = n.max(1) as f64;
    (
        fell,
        sim.robot.base().position_m.x - x_at_restart,
        est / n,
        truth / n,
    )
}

#[test]
fn a_controller_killed_mid_trot_and_restarted_leaves_the_robot_walking() {
    // A restart under the supervisor takes 0.5 to 0.9 s (poll, 250 ms backoff, start).
    for (gap, kill_at) in [(0.8, 4.0), (0.8, 4.13), (0.5, 5.07)] {
        let (fell, walked, est, truth) = restart_after(gap, kill_at);
        eprintln!(
            "silent {gap} s from {kill_at} s: fell {fell}, walked {walked:.2} m after, \
             estimated {est:.3} m/s against {truth:.3}"
        );
        assert!(!fell, "fell after a {gap} s silence at {kill_at} s");
        assert!(walked > 1.0, "walked on only {walked:.2} m");
        // Localisation dead-reckons on the new node's estimate: in a real-time drill it read
        // 0.1 of the true 0.4 m/s after a take-over and AMCL fell 12 m behind.
        assert!(
            (est - truth).abs() < 0.1 * truth,
            "after the take-over the estimate reads {est:.3} m/s, the robot walks {truth:.3}"
        );
    }
}
