//! `eval demo`: the blindfolded walk of a scenario, headless and faster than real time. Every
//! process of the stack runs in lockstep in one thread through its library, wired as the
//! topics wire them: the simulation node (with the person on the leash, who tugs at the
//! turns of their route), the locomotion node (stand-up ramp, then the model-based
//! controller), the force estimator, the tug monitor and the guide (intent), AMCL on the
//! scans, the controller's velocity estimate and the IMU's yaw rate (localisation), and the
//! planner. The referee of the `demo` process judges each walk.
//!
//! Variants of a scenario (`draw_variant`) move the start, the obstacles, the person's tug
//! (strength, length, how near the point), and, in half of them, which decision points turn.

use std::time::Instant;

use demo::{Referee, Summary};
use force_estimator::ForceEstimatorNode;
use intent::guide::Guide;
use intent::node::{IntentConfig, IntentNode, TugMonitor};
use ipc_types::{tug, BaseVelocity, VelocityCommand};
use localisation::node::LocalisationNode;
use locomotion::node::LocomotionNode;
use occupancy_map::decisions::{Choice, DecisionMap, Target};
use occupancy_map::{Cell, OccupancyMap};
use planner::config::PlannerConfig;
use planner::node::PlannerNode;
use planner::Planner;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::config::SimConfig;
use sim::leash::Turn;
use sim::node::SimNode;
use sim::scenario::{Destination, Scenario};
use sim::world::Obstacle;

/// Everything a walk needs besides its scenario.
pub struct DemoWorld<'a> {
    pub model: &'a RobotModel,
    pub map: &'a OccupancyMap,
    pub decisions: &'a DecisionMap,
    pub sim: &'a SimConfig,
    pub planner: &'a PlannerConfig,
    pub intent: &'a IntentConfig,
    pub amcl: &'a localisation::AmclConfig,
    pub cnn: &'a force_estimator::ForceCnn,
    /// Walk with this learned policy instead of the model-based controller (it reads the
    /// estimate of `cnn`, which should then be its co-trained estimator), inside the tracking
    /// trim when the flag is set, as `locomotion --controller learned` runs it.
    pub learned: Option<(&'a locomotion::policy::LearnedPolicy, bool)>,
    /// Print the referee's events as they happen.
    pub trace: bool,
    /// Walk each run on this condition's simulated robot (drawn with the run's seed) in
    /// place of `sim`'s physics and sensor errors.
    pub condition: Option<sim::Condition>,
    /// Write each walk's tug signal here (`walk-SEED.csv`: the estimate's lateral value at
    /// 50 Hz beside the person's tug and the leash's pull, [`SIGNAL_HEADER`]), for choosing
    /// the detector's settings offline (`eval tug-sweep`).
    pub signals: Option<&'a std::path::Path>,
    /// The model-based controller's settings (without `learned`); None: its defaults.
    pub model_based: Option<locomotion::mpc::ModelBasedConfig>,
}

/// The columns of a walk's signal file: time, the estimate's lateral value, the person's
/// tug along the robot's left (N; 0 when none), the leash's whole lateral pull in the
/// trunk's frame (N, the tug included), and the tug the detector reported at that sample
/// (+1 LEFT, -1 RIGHT, 0 none), and the planner's command the controller was tracking.
pub const SIGNAL_HEADER: &str = "t_s,estimate_y,tug_y_n,leash_y_n,detected,cmd_vx_m_s,cmd_wz_rad_s";

/// One walk's outcome.
#[derive(Debug, Clone)]
pub struct DemoRun {
    pub seed: u64,
    pub summary: Summary,
    /// The person's turns (point:side) and where the walk ends.
    pub route: String,
    pub tug_force_n: f64,
    pub wall_s: f64,
    pub why: String,
    /// The share of the walking estimates read while the velocity command changed, when
    /// no speed cue is taken (`ForceEstimate::command_steady` 0).
    pub cue_blind_share: f64,
}

fn free_around(map: &OccupancyMap, x: f64, y: f64, r: f64) -> bool {
    (0..16).all(|k| {
        let a = k as f64 * std::f64::consts::TAU / 16.0;
        (0..=4).all(|j| {
            let d = r * j as f64 / 4.0;
            map.at(x + d * a.cos(), y + d * a.sin()) == Cell::Free
        })
    })
}

/// A variant of `base` drawn from `seed`: the start moved up to 0.3 m along its heading and
/// 0.15 m across, its yaw by up to 0.1 rad; each obstacle moved up to 0.3 m in x and 0.1 m
/// in y; the tug 35 to 55 N for 0.3 to 0.5 s, given 0.1 to 0.6 m inside the point's radius;
/// and in half of the variants a new route: a random exit at each decision point from the
/// first on (at most three turns), ending where the walk reaches a goal.
pub fn draw_variant(
    base: &Scenario,
    map: &OccupancyMap,
    decisions: &DecisionMap,
    seed: u64,
) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = base.clone();
    s.seed = seed;
    let (sin, cos) = base.start.yaw_rad.sin_cos();
    loop {
        let along = rng.random_range(-0.3..=0.3);
        let across = rng.random_range(-0.15..=0.15);
        s.start.x = base.start.x + along * cos - across * sin;
        s.start.y = base.start.y + along * sin + across * cos;
        s.start.yaw_rad = base.start.yaw_rad + rng.random_range(-0.1..=0.1);
        if free_around(map, s.start.x, s.start.y, 0.4) {
            break;
        }
    }
    for (o, b) in s.obstacles.iter_mut().zip(&base.obstacles) {
        let (dx, dy) = (rng.random_range(-0.3..=0.3), rng.random_range(-0.1..=0.1));
        match (o, b) {
            (Obstacle::Box { x, y, .. }, Obstacle::Box { x: bx, y: by, .. })
            | (Obstacle::Cylinder { x, y, .. }, Obstacle::Cylinder { x: bx, y: by, .. }) => {
                *x = bx + dx;
                *y = by + dy;
            }
            _ => {}
        }
    }
    if let Some(r) = s.route.as_mut() {
        r.tug_force_n = rng.random_range(35.0..=55.0);
        r.tug_duration_s = rng.random_range(0.3..=0.5);
        r.tug_inside_radius_m = rng.random_range(0.1..=0.6);
    }
    if rng.random_bool(0.5) {
        if let Some(first) = decisions.first_ahead(map, s.start.x, s.start.y, s.start.yaw_rad) {
            for _ in 0..20 {
                let mut turns = Vec::new();
                let mut rng2 = ChaCha8Rng::seed_from_u64(rng.random());
                // A choice with no exit makes `walk` fail, and the route is drawn again.
                let walk = decisions.walk((s.start.x, s.start.y), first, |id| {
                    let c = match rng2.random_range(0..3) {
                        0 => Choice::Left,
                        1 => Choice::Right,
                        _ => Choice::Straight,
                    };
                    if c != Choice::Straight {
                        turns.push(Turn {
                            point: id,
                            side: if c == Choice::Left {
                                sim::leash::Side::Left
                            } else {
                                sim::leash::Side::Right
                            },
                        });
                    }
                    c
                });
                let Ok(places) = walk else { continue };
                if turns.is_empty() || turns.len() > 3 || places.len() > 6 {
                    continue;
                }
                let Some(&Target::Goal { x_m, y_m }) = places.last() else {
                    continue;
                };
                if let Some(r) = s.route.as_mut() {
                    r.turns = turns;
                }
                s.destination = Some(Destination {
                    x: x_m,
                    y: y_m,
                    name: format!("({x_m:.1}, {y_m:.1})"),
                    tolerance_m: base.destination.as_ref().map_or(0.6, |d| d.tolerance_m),
                });
                break;
            }
        }
    }
    s
}

fn route_text(s: &Scenario) -> String {
    let turns: Vec<String> = s
        .route
        .as_ref()
        .map(|r| {
            r.turns
                .iter()
                .map(|t| format!("{}:{:?}", t.point, t.side))
                .collect()
        })
        .unwrap_or_default();
    let end = s
        .destination
        .as_ref()
        .map_or(String::new(), |d| format!(" -> ({:.1}, {:.1})", d.x, d.y));
    format!("{}{end}", turns.join(" "))
}

/// Walks one scenario to its destination, a fall, or `limit_s` of simulated time.
pub fn run_demo(w: &DemoWorld, scenario: &Scenario, limit_s: f64) -> anyhow::Result<DemoRun> {
    let started = Instant::now();
    let mut referee = Referee::new(scenario, w.map, w.decisions, w.planner.footprint.clone())?;
    referee.report_every_s = 10.0;
    let script = scenario
        .turn_script(w.decisions)
        .map_err(|e| anyhow::anyhow!("{}: {e}", scenario.source.display()))?;
    let mut sim_cfg = w.sim.clone();
    sim_cfg.seed = scenario.seed;
    if let Some(c) = w.condition {
        sim_cfg = sim_cfg.with_trial(&c.trial(scenario.seed));
    }
    let mut node = SimNode::new(w.model, sim_cfg, scenario.clone(), Some(w.map));
    if let (Some(p), Some(script)) = (node.person.as_mut(), script) {
        p.route = Some(script);
    }
    let dt = w.sim.physics.dt_s;
    let mut loco = match w.learned {
        None => match w.model_based {
            None => LocomotionNode::new(w.model),
            Some(cfg) => LocomotionNode::with_controller(
                w.model,
                Box::new(locomotion::mpc::ModelBased::new(w.model, cfg)),
            ),
        },
        Some((policy, trim)) => {
            let policy = Box::new(locomotion::policy::LearnedPolicy::from_networks(
                policy.actor.clone(),
                policy.velocity_estimator.clone(),
                w.model.default_pose,
            ));
            if trim {
                LocomotionNode::with_controller(
                    w.model,
                    Box::new(locomotion::trim::TrackingTrim::new(
                        policy,
                        w.model,
                        locomotion::trim::TrackingTrimConfig::default(),
                    )),
                )
            } else {
                LocomotionNode::with_controller(w.model, policy)
            }
        }
    };
    // Every process's node, wired as the topics wire them.
    let mut estimator = ForceEstimatorNode::new(
        force_estimator::Estimator::new(w.cnn.clone(), w.model.default_pose).with_standing(w.model),
        force_estimator::DEFAULT_COMMAND_TIMEOUT_MS * 1_000_000,
    );
    let mut intent = IntentNode::new(
        TugMonitor::new(w.intent.tug),
        Some(Guide::new(
            w.map.clone(),
            w.decisions.clone(),
            w.intent.guide,
        )),
    )
    .with_cues(w.intent.cue);
    let mut planner = PlannerNode::new(Planner::new(w.map.clone(), w.planner.clone()));
    let mut localisation = LocalisationNode::new(localisation::Amcl::new(w.map.clone(), *w.amcl));
    localisation
        .amcl
        .init_pose(scenario.start.x, scenario.start.y, scenario.start.yaw_rad);
    let planner_every = (1.0 / (w.planner.rate_hz * dt)).round().max(1.0) as u64;
    let mut cmd = VelocityCommand::default();
    let mut why = String::new();
    let say = |t: f64, e: &dyn std::fmt::Display| {
        if w.trace {
            eprintln!("[{t:6.1} s] {e}");
        }
    };
    let mut signal = String::new();
    if w.signals.is_some() {
        signal.push_str(SIGNAL_HEADER);
        signal.push('\n');
    }
    let steps = (limit_s / dt) as u64;
    let (mut walking_estimates, mut blind_estimates) = (0u64, 0u64);
    for i in 0..steps {
        let t = node.robot.time_s();
        let out = node.step();
        if let Some(truth) = out.truth {
            for e in referee.on_truth(&truth) {
                say(t, &e);
            }
            if referee.arrived() {
                break;
            }
            if truth.fallen != 0 {
                why = format!("fell at {t:.1} s");
                break;
            }
        }
        if let Some(scan) = out.lidar {
            let v = loco.base_velocity();
            let velocity = BaseVelocity {
                velocity_body_m_s: v.map(|x| x as f32),
                ..Default::default()
            };
            // A rejected input is counted by the process; here the walk goes on as it would.
            let _ = localisation.on_base_velocity(&velocity);
            if let Some((pose, _)) = localisation.on_scan(&scan) {
                let _ = planner.on_pose(&pose, t);
                let _ = intent.on_pose(&pose);
            }
            let _ = planner.on_scan(&scan, t);
            intent.on_scan(&scan);
        }
        if let Some(state) = out.low_state {
            localisation.on_low_state(&state);
            if let Ok(Some(mut f)) = estimator.on_low_state(&state) {
                f.header.stamp_ns = node.sim_time_ns() as u64;
                loco.on_force(&f);
                if f.valid == 1 && f.standing == 0 {
                    walking_estimates += 1;
                    blind_estimates += u64::from(f.command_steady == 0);
                }
                let report = intent.on_force(&f).ok().flatten();
                if w.signals.is_some() {
                    let (tug_n, leash_n) = node.person.as_ref().map_or((0.0, 0.0), |p| {
                        let body = node.robot.base().orientation.inverse() * p.last_force_world_n;
                        (p.tug_lateral_n(t), body.y)
                    });
                    let detected = match &report {
                        Some(r) if r.event.side == tug::LEFT => 1,
                        Some(_) => -1,
                        None => 0,
                    };
                    signal.push_str(&format!(
                        "{t:.3},{:.5},{tug_n:.1},{leash_n:.2},{detected},{:.3},{:.3}\n",
                        f.value[1], cmd.vx_m_s, cmd.wz_rad_s
                    ));
                }
                if let Some(r) = report {
                    for e in referee.on_tug(&r.event) {
                        say(t, &e);
                    }
                }
                for c in intent.take_cues() {
                    for e in referee.on_cue(&c) {
                        say(t, &e);
                    }
                    let _ = planner.on_cue(&c);
                }
            }
            for r in intent.take_late_refusals() {
                for e in referee.on_tug(&r.event) {
                    say(t, &e);
                }
            }
            if i % planner_every == 0 {
                for g in intent.take_goals() {
                    for e in referee.on_goal(&g) {
                        say(t, &e);
                    }
                    let _ = planner.on_goal(&g);
                }
                // As the process does: zero while no tracked pose is fresh.
                cmd = planner.step(t).0;
                loco.on_command(&cmd);
                let _ = estimator.on_command(&cmd, state.header.robot_time_ns());
            }
            let low = loco.step(&state, dt);
            estimator.on_low_cmd(&low, state.header.robot_time_ns());
            node.handle_command(&low);
        }
    }
    if let Some(dir) = w.signals {
        let path = dir.join(format!("walk-{}.csv", scenario.seed));
        std::fs::write(&path, signal).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    let summary = referee.summary();
    if !summary.reached && why.is_empty() {
        why = if summary.wrong_turns > 0 {
            "a wrong turn".into()
        } else {
            format!("not there after {limit_s:.0} s")
        };
    }
    Ok(DemoRun {
        seed: scenario.seed,
        route: route_text(scenario),
        tug_force_n: scenario.route.as_ref().map_or(0.0, |r| r.tug_force_n),
        summary,
        wall_s: started.elapsed().as_secs_f64(),
        why,
        cue_blind_share: blind_estimates as f64 / walking_estimates.max(1) as f64,
    })
}

/// A walk on any map with decision points, drawn from `seed`: `eval navigation`'s route
/// (a start 3 to 4 m before a point, a random exit at each of up to six points until the
/// walk reaches a goal, boxes beside some legs), with one to three turns for the person to
/// tug, the tug's strength and timing drawn as [`draw_variant`] draws them; the person's
/// gait and the destination's tolerance from `template` (the sim config's scenario).
/// `map_path` is the map `map` and `decisions` were read from.
pub fn draw_on_map(
    template: &Scenario,
    map_path: &std::path::Path,
    map: &OccupancyMap,
    decisions: &DecisionMap,
    seed: u64,
) -> anyhow::Result<Scenario> {
    let Some(route) = template.route.as_ref() else {
        anyhow::bail!(
            "{}: the walk's template has no [route] (the person and their tugs)",
            template.source.display()
        );
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200 {
        let plan = crate::navigation::draw_route(decisions, map, rng.random(), 6);
        let Target::Goal { x_m, y_m } = plan.end else {
            continue;
        };
        let turns: Vec<Turn> = plan
            .steps
            .iter()
            .filter_map(|&(point, c)| match c {
                Choice::Left => Some(Turn {
                    point,
                    side: sim::leash::Side::Left,
                }),
                Choice::Right => Some(Turn {
                    point,
                    side: sim::leash::Side::Right,
                }),
                Choice::Straight => None,
            })
            .collect();
        if turns.is_empty() || turns.len() > 3 {
            continue;
        }
        let mut s = template.clone();
        s.name = format!("drawn on {}", map_path.display());
        s.map = Some(
            map_path
                .canonicalize()
                .unwrap_or_else(|_| map_path.to_path_buf()),
        );
        s.source = map_path.to_path_buf();
        s.seed = seed;
        s.start.x = plan.start.x_m;
        s.start.y = plan.start.y_m;
        s.start.yaw_rad = plan.start.yaw_rad;
        s.obstacles = plan.boxes;
        s.tugs.clear();
        s.pushes.clear();
        let mut r = route.clone();
        r.decisions = None;
        r.turns = turns;
        r.tug_force_n = rng.random_range(35.0..=55.0);
        r.tug_duration_s = rng.random_range(0.3..=0.5);
        r.tug_inside_radius_m = rng.random_range(0.1..=0.6);
        s.route = Some(r);
        s.destination = Some(Destination {
            x: x_m,
            y: y_m,
            name: format!("({x_m:.1}, {y_m:.1})"),
            tolerance_m: template.destination.as_ref().map_or(0.6, |d| d.tolerance_m),
        });
        return Ok(s);
    }
    anyhow::bail!(
        "{}: no walk from a decision point to a goal with a turn on the way in 200 draws (seed {seed})",
        decisions.source.display()
    )
}

/// Which walks [`evaluate`] runs.
#[derive(Debug, Clone, Copy)]
pub enum Walks<'a> {
    /// `base` itself each time (only the sensor noise differs).
    AsWritten,
    /// [`draw_variant`]s of `base`.
    Variants,
    /// [`draw_on_map`] on the world's map (read from this file), `base` the template.
    OnMap(&'a std::path::Path),
}

/// Runs walks `seed + k` for k in 0..n on `threads` threads, printing a line per walk.
pub fn evaluate(
    w: &DemoWorld,
    base: &Scenario,
    n: usize,
    seed: u64,
    threads: usize,
    walks: Walks,
    limit_s: f64,
) -> anyhow::Result<Vec<DemoRun>> {
    let start = Instant::now();
    let results = crate::run_parallel(
        n,
        threads,
        |k| {
            let s = match walks {
                Walks::AsWritten => {
                    let mut s = base.clone();
                    s.seed = base.seed.wrapping_add(seed + k as u64);
                    s
                }
                Walks::Variants => draw_variant(base, w.map, w.decisions, seed + k as u64),
                Walks::OnMap(path) => draw_on_map(base, path, w.map, w.decisions, seed + k as u64)?,
            };
            run_demo(w, &s, limit_s)
        },
        |d, n, eta, r: &anyhow::Result<DemoRun>| {
            let Ok(r) = r else { return };
            let m = &r.summary;
            eprintln!(
                "  {d}/{n} seed {} {} {:.1} s, {:.1} m, route {}, tugs {:.0} N given {} detected {}, clearance {:.2} / person {:.2} m{} ({:.0} s, eta {eta:.0} s)",
                r.seed,
                if m.reached { "ok  " } else { "FAIL" },
                m.time_s,
                m.distance_m,
                r.route,
                r.tug_force_n,
                m.tugs_given,
                m.tugs_detected,
                m.min_clearance_obstacles_m,
                m.min_clearance_person_m,
                if m.reached { String::new() } else { format!(": {}", r.why) },
                start.elapsed().as_secs_f64()
            );
        },
    );
    results.into_iter().collect()
}

/// The walks as CSV.
pub fn csv(runs: &[DemoRun]) -> String {
    let mut s = String::from(
        "seed,reached,time_s,distance_m,min_clearance_m,min_clearance_person_m,falls,collisions,tugs_given,tugs_detected,tugs_acted,tugs_refused,wrong_turns,late_turns,cues_acted,cue_blind_share,tug_force_n,route,wall_s,why\n",
    );
    for r in runs {
        let m = &r.summary;
        s.push_str(&format!(
            "{},{},{:.2},{:.2},{:.4},{:.4},{},{},{},{},{},{},{},{},{},{:.3},{:.1},\"{}\",{:.1},\"{}\"\n",
            r.seed,
            u8::from(m.reached),
            m.time_s,
            m.distance_m,
            m.min_clearance_obstacles_m,
            m.min_clearance_person_m,
            m.falls,
            m.collisions,
            m.tugs_given,
            m.tugs_detected,
            m.tugs_acted,
            m.tugs_refused,
            m.wrong_turns,
            m.late_turns,
            m.cues_acted,
            r.cue_blind_share,
            r.tug_force_n,
            r.route,
            r.wall_s,
            r.why.replace('"', "'")
        ));
    }
    s
}
