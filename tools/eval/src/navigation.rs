//! `eval navigation`: guided walks on the hallway, in-process and in lockstep. The simulated
//! A1 walks under the model-based controller, the planner steers it from the simulation's
//! ray-cast scans, and the guide (intent's route logic) picks each next goal; a scripted
//! person tugs LEFT or RIGHT on the way into each decision point. Boxes the map does not
//! show stand in the corridors. Localisation is the true pose, or AMCL as the stack runs it
//! (`World::amcl`: the scans, the controller's velocity estimate and the IMU's yaw rate).
//!
//! A route succeeds when the robot reaches the last place of its script, along the script's
//! decision points, without touching anything, without falling, within its time limit.

use std::path::Path;
use std::time::Instant;

use intent::guide::{Guide, GuideConfig, Phase};
use intent::Side;
use ipc_types::{tug, BaseVelocity, TugEvent, VelocityCommand};
use localisation::node::LocalisationNode;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use nalgebra::Vector3;
use occupancy_map::costmap::Costmap;
use occupancy_map::decisions::{Choice, DecisionMap, Target};
use occupancy_map::{Cell, OccupancyMap};
use planner::config::PlannerConfig;
use planner::{Planner, Pose, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::lidar::{Lidar, LidarConfig};
use sim::sensors::{SensorNoise, Sensors};
use sim::world::Obstacle;
use sim::{PhysicsConfig, SimRobot};

/// One route: where it starts, the choices at each decision point, the boxes in the way.
#[derive(Debug, Clone)]
pub struct RoutePlan {
    pub seed: u64,
    pub start: Pose,
    /// The decision points in order, with the choice the person makes at each.
    pub steps: Vec<(u32, Choice)>,
    /// Where the walk ends: the last exit's target.
    pub end: Target,
    pub boxes: Vec<Obstacle>,
    /// Length of the legs between the start, the points and the end (m, straight lines).
    pub length_m: f64,
}

fn target_xy(d: &DecisionMap, t: Target) -> (f64, f64) {
    d.position(t).expect("validated target")
}

/// Draws a route of up to `decisions` choices from the seed: a random point and arrival, a
/// start 3 to 4 m back along the arrival, a random available exit at each point (never a
/// U-turn: the file has none), a box beside the centre line of some legs.
pub fn draw_route(d: &DecisionMap, map: &OccupancyMap, seed: u64, decisions: usize) -> RoutePlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    loop {
        let p = &d.points[rng.random_range(0..d.points.len())];
        let a = &p.arrivals[rng.random_range(0..p.arrivals.len())];
        let back = rng.random_range(3.0..4.0);
        let (sx, sy) = (
            p.x_m - back * a.heading_rad.cos(),
            p.y_m - back * a.heading_rad.sin(),
        );
        // Room to stand: free floor all round within 0.45 m.
        let roomy = (0..16).all(|k| {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            (1..=9).all(|j| {
                let r = j as f64 * 0.05;
                map.at(sx + r * a.cos(), sy + r * a.sin()) == Cell::Free
            })
        });
        if !roomy {
            continue;
        }
        // A start in plain sight of its point and nearer to it than to any other.
        if d.points.iter().any(|q| {
            q.id != p.id && (q.x_m - sx).hypot(q.y_m - sy) < (p.x_m - sx).hypot(p.y_m - sy) + 0.5
        }) {
            continue;
        }
        let start = Pose {
            x_m: sx,
            y_m: sy,
            yaw_rad: a.heading_rad,
        };
        let mut steps = Vec::new();
        let (mut here, mut heading) = (p.clone(), a.heading_rad);
        let mut legs = vec![((sx, sy), (p.x_m, p.y_m))];
        let end = loop {
            let arrival = here.arrival(heading).expect("the file's own heading");
            let choices: Vec<Choice> = [Choice::Left, Choice::Right, Choice::Straight]
                .into_iter()
                .filter(|c| arrival.exit(*c).is_some())
                .collect();
            let choice = choices[rng.random_range(0..choices.len())];
            let exit = arrival.exit(choice).expect("filtered");
            steps.push((here.id, choice));
            let (tx, ty) = target_xy(d, exit.target);
            legs.push(((here.x_m, here.y_m), (tx, ty)));
            match exit.target {
                Target::Point(id) if steps.len() < decisions => {
                    heading = (ty - here.y_m).atan2(tx - here.x_m);
                    here = d.point(id).expect("validated").clone();
                }
                t => break t,
            }
        };
        // Boxes: on about half the legs, 0.4 to 0.6 m, beside the centre line, at least
        // 1.5 m from either end of the leg (so junctions stay open).
        let mut boxes = Vec::new();
        for &((x0, y0), (x1, y1)) in &legs {
            let len = (x1 - x0).hypot(y1 - y0);
            if len < 4.0 || !rng.random_bool(0.5) {
                continue;
            }
            let s = rng.random_range(1.5..len - 1.5);
            let (ux, uy) = ((x1 - x0) / len, (y1 - y0) / len);
            let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let offset = side * rng.random_range(0.45..0.6);
            let size = rng.random_range(0.4..0.6);
            let (bx, by) = (x0 + ux * s - uy * offset, y0 + uy * s + ux * offset);
            let clear_of = |(x, y): (f64, f64)| (x - bx).hypot(y - by) > 1.5;
            let end_xy = legs.last().map_or((sx, sy), |l| l.1);
            // The box stands on free floor and leaves at least 1 m open beside it (the
            // pillar in the main corridor could otherwise close it off with a box).
            let h = size / 2.0;
            let on_floor = [(-h, -h), (-h, h), (h, -h), (h, h), (0.0, 0.0)]
                .iter()
                .all(|(dx, dy)| map.at(bx + dx, by + dy) == Cell::Free);
            let (px, py) = (uy * side, -ux * side); // toward the open side
            let open = [-h, 0.0, h].iter().all(|along| {
                let (ex, ey) = (bx + px * h + ux * along, by + py * h + uy * along);
                map.raycast(ex, ey, py.atan2(px), 1.0).is_none()
            });
            if on_floor && open && clear_of((sx, sy)) && clear_of(end_xy) {
                boxes.push(Obstacle::Box {
                    x: bx,
                    y: by,
                    size_x: size,
                    size_y: size,
                    yaw_rad: 0.0,
                    height: 0.6,
                });
            }
        }
        let length_m = legs
            .iter()
            .map(|((a, b), (c, e))| (c - a).hypot(e - b))
            .sum();
        return RoutePlan {
            seed,
            start,
            steps,
            end,
            boxes,
            length_m,
        };
    }
}

/// A handler's body this close to a wall or a box (m) is against it.
pub const HANDLER_CONTACT_M: f64 = 0.01;

/// What one route did.
#[derive(Debug, Clone)]
pub struct RouteResult {
    pub plan: RoutePlan,
    pub success: bool,
    pub collided: bool,
    pub fell: bool,
    /// The guide's decision points in the order it went to them matched the script.
    pub followed_script: bool,
    /// Least clearance of the planner's footprint from the true world (walls and boxes).
    pub min_clearance_m: f64,
    /// The handler's least clearance from walls and boxes (with a person on the leash).
    pub min_clearance_handler_m: f64,
    /// Times the handler's body came against a wall or a box.
    pub handler_contacts: u32,
    pub time_s: f64,
    pub refused_tugs: usize,
    pub why: String,
    /// Wall-clock time of each planner cycle (scan merge and step), seconds.
    pub cycle_s: Vec<f64>,
    /// The largest distance between the pose driven on and the truth (m; 0 without AMCL).
    pub max_pose_error_m: f64,
    /// Tugs the person gave, and tug events the detector raised (any disposition).
    pub tugs_given: usize,
    pub tugs_detected: usize,
    /// Detected tugs the guide acted on.
    pub tugs_acted: usize,
    /// 1 when the walk left the script's sequence of decision points (a wrong turn).
    pub wrong_turns: usize,
}

/// The true world as the planner's clearance grid: the map with the boxes drawn in.
fn truth_costmap(map: &OccupancyMap, boxes: &[Obstacle]) -> Costmap {
    Costmap::new(sim::world::with_boxes(map, boxes))
}

pub struct World<'a> {
    pub model: &'a RobotModel,
    pub map: &'a OccupancyMap,
    pub decisions: &'a DecisionMap,
    pub planner: &'a PlannerConfig,
    /// Print the walk as it goes (pose, command, goals, tugs), for one route at a time.
    pub trace: bool,
    /// Localise with AMCL (these settings) instead of taking the true pose.
    pub amcl: Option<&'a localisation::AmclConfig>,
    /// How the person says where to go.
    pub tugs: TugMode<'a>,
    /// The handler's body radius (m) walls and boxes stop (`sim::leash::PersonConfig::
    /// body_radius_m`; 0: a point, as the stack's person is by default).
    pub handler_body_m: f64,
}

/// How the scripted person's choices reach the guide.
#[derive(Clone, Copy)]
pub enum TugMode<'a> {
    /// Straight into `Guide::on_tug`: the route logic alone.
    Direct,
    /// As in the stack: a person on the leash (following, pulling when it goes taut) yanks it
    /// sideways; the force estimator reads the robot's own sensors, the tug detector finds
    /// the peak, and its TugEvent goes to the guide.
    Leash {
        cnn: &'a force_estimator::ForceCnn,
        detector: intent::TugDetectorConfig,
        /// Tug strength (N) and length (s), drawn per tug from these ranges.
        force_n: (f64, f64),
        duration_s: (f64, f64),
    },
}

/// Runs one route to its end or its time limit.
pub fn run_route(w: &World, plan: RoutePlan) -> RouteResult {
    let mut robot = SimRobot::new(w.model, PhysicsConfig::default());
    let z = robot.base().position_m.z;
    robot.set_base_pose(
        Vector3::new(plan.start.x_m, plan.start.y_m, z),
        plan.start.yaw_rad,
    );
    sim::world::build(&mut robot, Some(w.map), &plan.boxes);
    robot.settle_in_default_pose(0.5);
    let mut sensors = Sensors::new(
        SensorNoise::default(),
        ChaCha8Rng::seed_from_u64(plan.seed ^ 0x5eed),
    );
    let mut lidar = Lidar::new(
        LidarConfig::default(),
        ChaCha8Rng::seed_from_u64(plan.seed ^ 0x1da7),
    );
    let mut ctrl = ModelBased::new(w.model, ModelBasedConfig::default());
    let mut planner = Planner::new(w.map.clone(), w.planner.clone());
    let mut guide = Guide::new(w.map.clone(), w.decisions.clone(), GuideConfig::default());
    let truth = truth_costmap(w.map, &plan.boxes);
    let footprint = w.planner.footprint.clone();
    let dt = robot.config().dt_s;
    let planner_every = (1.0 / (w.planner.rate_hz * dt)).round().max(1.0) as usize;
    let scan_every = (1.0 / (lidar.config.rate_hz * dt)).round().max(1.0) as usize;
    let limit_s = 2.5 * plan.length_m / w.planner.limits.vx_max_m_s + 30.0;
    let mut command = VelocityCommand::default();
    let mut result = RouteResult {
        plan: plan.clone(),
        success: false,
        collided: false,
        fell: false,
        followed_script: true,
        min_clearance_m: f64::INFINITY,
        min_clearance_handler_m: f64::INFINITY,
        handler_contacts: 0,
        time_s: 0.0,
        refused_tugs: 0,
        why: String::new(),
        cycle_s: Vec::new(),
        max_pose_error_m: 0.0,
        tugs_given: 0,
        tugs_detected: 0,
        tugs_acted: 0,
        wrong_turns: 0,
    };
    let mut person = match w.tugs {
        TugMode::Direct => None,
        TugMode::Leash { .. } => {
            let mut p = sim::leash::Person::behind(
                &robot,
                sim::leash::PersonConfig {
                    body_radius_m: w.handler_body_m,
                    ..Default::default()
                },
            );
            p.surroundings = Some(sim::leash::Surroundings::new(w.map, &plan.boxes));
            Some(p)
        }
    };
    let mut estimator = match w.tugs {
        TugMode::Leash { cnn, detector, .. } => Some((
            force_estimator::Estimator::new(cnn.clone(), w.model.default_pose),
            intent::node::TugMonitor::new(detector),
        )),
        TugMode::Direct => None,
    };
    let mut tug_rng = ChaCha8Rng::seed_from_u64(plan.seed ^ 0x7a6);
    let mut handler_touching = false;
    // With AMCL, the localisation process's node (odometry between scans, then the scan).
    let mut localisation = w.amcl.map(|cfg| {
        let mut n = LocalisationNode::new(localisation::Amcl::new(w.map.clone(), *cfg));
        n.amcl
            .init_pose(plan.start.x_m, plan.start.y_m, plan.start.yaw_rad);
        n
    });
    let mut believed: Option<Pose> = None;
    let mut visited: Vec<u32> = Vec::new();
    // Where the guide sent the robot, in order, against where the script leads.
    let mut went: Vec<(f64, f64)> = Vec::new();
    let mut expected: Vec<(f64, f64)> = plan
        .steps
        .iter()
        .map(|(p, _)| target_xy(w.decisions, Target::Point(*p)))
        .collect();
    expected.push(target_xy(w.decisions, plan.end));
    let mut tugged: Vec<u32> = Vec::new();
    let end_xy = target_xy(w.decisions, plan.end);
    let true_pose = |robot: &SimRobot| {
        let b = robot.base();
        let yaw = b.orientation.euler_angles().2;
        Pose {
            x_m: b.position_m.x,
            y_m: b.position_m.y,
            yaw_rad: yaw,
        }
    };
    for i in 0..(limit_s / dt) as usize {
        let t = i as f64 * dt;
        if i % planner_every == 0 {
            let truth_pose = true_pose(&robot);
            let started = Instant::now();
            let scan = (i % scan_every == 0).then(|| {
                let mut s = lidar.scan(&robot);
                s.header.sim_time_ns = (robot.time_s() * 1e9).round() as i64;
                s
            });
            if let (Some(l), Some(scan)) = (localisation.as_mut(), scan.as_ref()) {
                let velocity = BaseVelocity {
                    velocity_body_m_s: ctrl.base_velocity().map(|x| x as f32),
                    ..Default::default()
                };
                // A non-finite estimate is refused there, as in the process.
                let _ = l.on_base_velocity(&velocity);
                if let Some((p, _)) = l.on_scan(scan) {
                    believed = Pose::from_msg(&p);
                }
            }
            let pose = if localisation.is_some() {
                believed.unwrap_or(plan.start)
            } else {
                truth_pose
            };
            result.max_pose_error_m = result
                .max_pose_error_m
                .max((pose.x_m - truth_pose.x_m).hypot(pose.y_m - truth_pose.y_m));
            if let Some(scan) = scan {
                planner.on_scan(&scan, pose, t);
                guide.on_pose(pose);
                guide.on_scan(&scan);
            } else {
                guide.on_pose(pose);
            }
            // The scripted person: a tug on the way into each point whose choice is a side.
            if let Phase::ToPoint { id, .. } = *guide.phase() {
                if visited.last() != Some(&id) {
                    visited.push(id);
                }
                let q = w.decisions.point(id).expect("validated");
                // Handed straight to the guide, a tug can come late; through the leash it
                // must come as the robot enters the radius, for the detector's second.
                let at = match w.tugs {
                    TugMode::Direct => 0.7 * q.radius_m,
                    TugMode::Leash { .. } => q.radius_m - 0.1,
                };
                let near = (q.x_m - pose.x_m).hypot(q.y_m - pose.y_m) < at;
                let choice = plan.steps.iter().find(|(p, _)| *p == id).map(|(_, c)| *c);
                if near && !tugged.contains(&id) {
                    tugged.push(id);
                    let side = match choice {
                        Some(Choice::Left) => Some(Side::Left),
                        Some(Choice::Right) => Some(Side::Right),
                        _ => None,
                    };
                    if let (
                        Some(side),
                        TugMode::Leash {
                            force_n,
                            duration_s,
                            ..
                        },
                    ) = (side, w.tugs)
                    {
                        result.tugs_given += 1;
                        if let Some(p) = person.as_mut() {
                            p.tug(sim::leash::Tug {
                                at_s: robot.time_s(),
                                side: match side {
                                    Side::Left => sim::leash::Side::Left,
                                    Side::Right => sim::leash::Side::Right,
                                },
                                force_n: tug_rng.random_range(force_n.0..=force_n.1),
                                duration_s: tug_rng.random_range(duration_s.0..=duration_s.1),
                            });
                        }
                    } else if let Some(side) = side {
                        result.tugs_given += 1;
                        let out = guide.on_tug(side, TugEvent::default());
                        if w.trace {
                            eprintln!(
                                "t {t:5.2} tug {side:?} at point {id}: {:?} {:?}",
                                out.event.disposition, out.refusal
                            );
                        }
                        if out.event.disposition == tug::REFUSED {
                            result.refused_tugs += 1;
                        }
                    }
                }
            }
            result.refused_tugs += std::mem::take(&mut guide.late_refusals).len();
            for g in guide.take_goals() {
                if g.kind == 0 {
                    went.push((g.x_m, g.y_m));
                }
                if w.trace {
                    eprintln!(
                        "t {t:5.2} goal {} ({:.1}, {:.1}) point {} stop {} phase {:?}",
                        g.goal_id,
                        g.x_m,
                        g.y_m,
                        g.decision_point_id,
                        g.kind,
                        guide.phase()
                    );
                }
                if let Some(goal) = planner::Goal::from_msg(&g) {
                    planner.set_goal(goal);
                }
            }
            let d = planner.step(pose, t);
            result.cycle_s.push(started.elapsed().as_secs_f64());
            if w.trace && i % (planner_every * 5) == 0 {
                let b = robot.base();
                let (r, p, _) = b.orientation.euler_angles();
                eprintln!(
                    "t {t:5.2} pose ({:.2}, {:.2}, {:.2}) cmd ({:.2}, {:.2}, {:.2}) {} v ({:.2}, {:.2}) roll {r:.2} pitch {p:.2} z {:.3}",
                    pose.x_m, pose.y_m, pose.yaw_rad, d.command.vx_m_s, d.command.vy_m_s, d.command.wz_rad_s,
                    d.status.name(), b.linear_velocity_world_m_s.x, b.linear_velocity_world_m_s.y, b.position_m.z
                );
            }
            command = VelocityCommand {
                vx_m_s: d.command.vx_m_s as f32,
                vy_m_s: d.command.vy_m_s as f32,
                wz_rad_s: d.command.wz_rad_s as f32,
                ..Default::default()
            };
            let clear = planner::dwa::footprint_clearance(&truth, &footprint, truth_pose);
            result.min_clearance_m = result.min_clearance_m.min(clear);
            if let Some(p) = &person {
                // The handler's body against the true walls and boxes (the referee's measure).
                let r = sim::leash::HANDLER_HALF_WIDTH_M;
                let c = truth.clearance(p.position.x, p.position.y) - r;
                result.min_clearance_handler_m = result.min_clearance_handler_m.min(c);
                let touching = c <= HANDLER_CONTACT_M;
                if touching && !handler_touching {
                    result.handler_contacts += 1;
                }
                handler_touching = touching;
            }
            let at_end = (end_xy.0 - truth_pose.x_m).hypot(end_xy.1 - truth_pose.y_m);
            let done = match plan.end {
                Target::Goal { .. } => {
                    matches!(guide.phase(), Phase::Holding { .. }) && at_end < 0.6
                }
                // With AMCL the guide judges "reached" on its own pose: it has reached the
                // last point once it sends the robot on from there.
                Target::Point(_) => {
                    at_end < GuideConfig::default().reach_m || went.len() > expected.len()
                }
            };
            if done {
                result.success = true;
                result.time_s = t;
                break;
            }
            if matches!(d.status, Status::NoPath | Status::Blocked | Status::Stalled)
                && result.why.is_empty()
            {
                result.why = format!("planner {} at t = {t:.1} s", d.status.name());
            }
        }
        let state = sensors.low_state(&robot);
        if let Some(l) = localisation.as_mut() {
            l.on_low_state(&state);
        }
        let mut force = None;
        if let Some((est, monitor)) = estimator.as_mut() {
            if let Some(fe) = est.on_low_state(&state, &command, dt) {
                if let Some(ev) = monitor.on_force(&fe) {
                    result.tugs_detected += 1;
                    let side = if ev.side == tug::LEFT {
                        Side::Left
                    } else {
                        Side::Right
                    };
                    let out = guide.on_tug(side, ev);
                    match out.event.disposition {
                        tug::ACTED => result.tugs_acted += 1,
                        tug::REFUSED => result.refused_tugs += 1,
                        _ => {}
                    }
                    if w.trace {
                        eprintln!(
                            "t {t:5.2} detected {side:?} (peak {:.2}): {} {:?}",
                            ev.peak_value, out.event.disposition, out.refusal
                        );
                    }
                }
                force = Some(fe);
            }
        }
        let low = ctrl.step(&state, &command, force.as_ref(), dt);
        if let Some((est, _)) = estimator.as_mut() {
            est.on_low_cmd(&low);
        }
        if let Some(p) = person.as_mut() {
            let now = robot.time_s();
            p.update(&mut robot, now, dt);
        }
        robot.step_low_cmd(&low);
        if robot.non_foot_contact() {
            result.fell = true;
            result.why = format!("fell at t = {t:.1} s");
            break;
        }
        if robot.touches_world() {
            result.collided = true;
            result.why = format!("touched a wall or a box at t = {t:.1} s");
            break;
        }
        result.time_s = t;
    }
    let same = |a: &(f64, f64), b: &(f64, f64)| (a.0 - b.0).hypot(a.1 - b.1) < 0.1;
    // A route that ends at a point has, on reaching it, already been sent on to the next.
    let beyond = usize::from(matches!(plan.end, Target::Point(_)));
    let diverged = went.len() > expected.len() + beyond
        || went.iter().zip(&expected).any(|(a, b)| !same(a, b));
    result.wrong_turns = usize::from(diverged);
    result.followed_script = !diverged && went.len() >= expected.len();
    if result.success && !result.followed_script {
        result.success = false;
        result.why = format!("went to {went:?}, not {expected:?} (points {visited:?})");
    } else if diverged && !result.success && result.why.is_empty() {
        result.why = format!("a wrong turn: went to {went:?}, not {expected:?}");
    }
    if !result.success && result.why.is_empty() {
        result.why = format!("not there after {:.0} s", result.time_s);
    }
    result
}

/// A map_server map and the decision points beside it (`NAME.decisions.yaml`); the error
/// names the file that is missing or wrong.
pub fn load_world(map_yaml: &Path) -> anyhow::Result<(OccupancyMap, DecisionMap)> {
    use anyhow::Context;
    let map = OccupancyMap::load(map_yaml)?;
    let path = DecisionMap::path_beside(map_yaml);
    if !path.is_file() {
        anyhow::bail!(
            "{}: no decision points for {} (draft them: `decisions draft {}`, docs/your-building.md)",
            path.display(),
            map_yaml.display(),
            map_yaml.display()
        );
    }
    let decisions = DecisionMap::load(&path, &map)
        .with_context(|| format!("the decision points of {}", map_yaml.display()))?;
    Ok((map, decisions))
}

/// Runs routes `seed + k` for k in 0..n on `threads` threads, printing one line per route.
pub fn evaluate(
    w: &World,
    n: usize,
    decisions: usize,
    seed: u64,
    threads: usize,
) -> Vec<RouteResult> {
    let start = Instant::now();
    crate::run_parallel(
        n,
        threads,
        |k| {
            run_route(
                w,
                draw_route(w.decisions, w.map, seed + k as u64, decisions),
            )
        },
        |d, n, eta, r: &RouteResult| {
            eprintln!(
                "  {d}/{n} seed {} {} {:.1} m in {:.1} s, {} boxes, clearance {:.3} m{} ({:.0} s, eta {eta:.0} s)",
                r.plan.seed,
                if r.success { "ok  " } else { "FAIL" },
                r.plan.length_m,
                r.time_s,
                r.plan.boxes.len(),
                r.min_clearance_m,
                if r.success { String::new() } else { format!(": {}", r.why) },
                start.elapsed().as_secs_f64()
            )
        },
    )
}

/// The routes as CSV.
pub fn csv(results: &[RouteResult]) -> String {
    let mut s = String::from(
        "seed,success,collided,fell,followed_script,length_m,time_s,boxes,min_clearance_m,refused_tugs,tugs_given,tugs_detected,tugs_acted,max_pose_error_m,choices,why\n",
    );
    for r in results {
        let choices: Vec<String> = r
            .plan
            .steps
            .iter()
            .map(|(p, c)| format!("{p}:{c:?}"))
            .collect();
        s.push_str(&format!(
            "{},{},{},{},{},{:.2},{:.2},{},{:.4},{},{},{},{},{:.3},{},\"{}\"\n",
            r.plan.seed,
            u8::from(r.success),
            u8::from(r.collided),
            u8::from(r.fell),
            u8::from(r.followed_script),
            r.plan.length_m,
            r.time_s,
            r.plan.boxes.len(),
            r.min_clearance_m,
            r.refused_tugs,
            r.tugs_given,
            r.tugs_detected,
            r.tugs_acted,
            r.max_pose_error_m,
            choices.join(" "),
            r.why.replace('"', "'")
        ));
    }
    s
}
