//! The blindfolded walk headless: the shortened demo scenario through every process's library
//! in lockstep (the person tugs RIGHT and then LEFT through the leash; the estimator, the
//! detector and the guide must turn the robot), and the variants `eval demo` draws.

use std::path::{Path, PathBuf};

use eval::demo::{draw_variant, run_demo, DemoWorld};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use sim::scenario::Scenario;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load<T: serde::de::DeserializeOwned + ipc_runtime::config::Validate>(p: &str) -> T {
    ipc_runtime::config::load(&root().join(p)).unwrap_or_else(|e| panic!("{e}"))
}

/// `scenario` walked headless with the shipped configs and models; with `cues_on`, the guide
/// acting on the handler's speed cues and the model-based controller standing still after a
/// stop (both off in the shipped configs: false stops on the stack's walks). `DEMO_TRACE=1`
/// prints the walk's events.
fn walk(scenario: &Scenario, cues_on: bool, limit_s: f64) -> eval::demo::DemoRun {
    let map = OccupancyMap::load(&scenario.map_path().unwrap()).unwrap();
    let decisions = DecisionMap::load(&scenario.decisions_path().unwrap(), &map).unwrap();
    let sim: sim::config::SimConfig = load("config/sim/sim.toml");
    let planner: planner::config::PlannerConfig = load("config/planner.toml");
    let mut intent: intent::node::IntentConfig = load("config/intent.toml");
    intent.guide.act_on_cues = cues_on;
    let loc: localisation::config::LocalisationConfig = load("config/localisation.toml");
    let bytes = std::fs::read(root().join("config/models/force_estimator.safetensors")).unwrap();
    let cnn = force_estimator::ForceCnn::from_safetensors(&bytes).unwrap();
    let model = eval::force_tolerance::model();
    let world = DemoWorld {
        condition: None,
        learned: None,
        model: &model,
        map: &map,
        decisions: &decisions,
        sim: &sim,
        planner: &planner,
        intent: &intent,
        amcl: &loc.amcl,
        cnn: &cnn,
        trace: std::env::var("DEMO_TRACE").is_ok(),
        signals: None,
        // Standing still, the legs' statics read the push that walks it on; trotting in place
        // they read nothing.
        model_based: cues_on.then(|| locomotion::mpc::ModelBasedConfig {
            push_speed_filter_s: 0.05,
            ..Default::default()
        }),
    };
    run_demo(&world, scenario, limit_s).unwrap()
}

#[test]
fn the_shortened_demo_walks_to_its_destination_headless() {
    let scenario = Scenario::load(&root().join("config/scenarios/hallway-short.toml")).unwrap();
    let r = walk(&scenario, false, 90.0);
    let s = &r.summary;
    eprintln!("{s}\n{r:?}");
    assert!(s.reached, "{}", r.why);
    assert_eq!((s.falls, s.collisions, s.wrong_turns), (0, 0, 0));
    assert_eq!(s.tugs_given, 2);
    assert!(s.tugs_acted >= 2, "both tugs acted on: {s:?}");
    assert_eq!(s.points_reached.first(), Some(&7));
    assert!(s.min_clearance_obstacles_m > 0.0);

    // Variants move the start and the tugs and sometimes change the route, always to a
    // route the map's decision points can walk.
    let map = OccupancyMap::load(&scenario.map_path().unwrap()).unwrap();
    let decisions = DecisionMap::load(&scenario.decisions_path().unwrap(), &map).unwrap();
    let demo = Scenario::load(&root().join("config/scenarios/hallway-demo.toml")).unwrap();
    let variants: Vec<Scenario> = (1..9)
        .map(|k| draw_variant(&demo, &map, &decisions, k))
        .collect();
    assert!(variants
        .iter()
        .any(|v| v.route.as_ref().unwrap().turns != demo.route.as_ref().unwrap().turns));
    for v in &variants {
        assert!(
            (v.start.x - demo.start.x).abs() <= 0.31 && (v.start.y - demo.start.y).abs() <= 0.31
        );
        let f = v.route.as_ref().unwrap().tug_force_n;
        assert!((35.0..=55.0).contains(&f), "{f}");
        demo::expected_route(v, &map, &decisions).expect("a walkable route");
    }
}

/// The handler's speed cues on the walk (issue 33): a firm pull back on the leash stops the
/// robot where it stands within a second of the pull, and a push forward walks it on to the
/// destination, through the same nodes the stack runs (the force estimator's standing
/// statics, the intent node's cue detector, the planner's speed scale).
#[test]
fn a_firm_pull_back_stops_the_walk_within_a_second_and_a_push_walks_it_on() {
    use sim::leash::{Pull, PullDirection};
    let mut scenario = Scenario::load(&root().join("config/scenarios/hallway-short.toml")).unwrap();
    // On the straight between the person's two turns (their tugs at about 8 s and 26 s).
    let pull_at_s = 15.0;
    scenario.pulls = vec![
        Pull {
            at_s: pull_at_s,
            direction: PullDirection::Back,
            force_n: 60.0,
            duration_s: 0.6,
        },
        Pull {
            at_s: 21.0,
            direction: PullDirection::Forward,
            force_n: 35.0,
            duration_s: 0.6,
        },
    ];
    let r = walk(&scenario, true, 100.0);
    let s = &r.summary;
    eprintln!("{s}\n{r:?}");
    let &(cue_at, stood_at) = s.stops.first().expect("the firm pull taken for a stop");
    assert!(
        cue_at >= pull_at_s && cue_at < pull_at_s + 0.6,
        "the stop cue during the pull: {:?}",
        s.stops
    );
    assert!(
        stood_at - pull_at_s <= 1.0,
        "standing within 1 s of the pull: {:?}",
        s.stops
    );
    assert!(s.cues_acted >= 2, "the push walked it on: {s:?}");
    assert!(s.reached, "{}", r.why);
    assert_eq!((s.falls, s.collisions, s.wrong_turns), (0, 0, 0));
}

/// `eval demo --map`: walks drawn on another building's decision points start on its free
/// floor before a point, turn only where the file has an exit, and end at one of its goals.
#[test]
fn walks_drawn_on_another_map_follow_its_decision_points_to_a_goal() {
    let yaml = root().join("maps/office.yaml");
    let (map, decisions) = eval::navigation::load_world(&yaml).unwrap();
    let template = Scenario::load(&root().join("config/scenarios/hallway-demo.toml")).unwrap();
    let goals: Vec<(f64, f64)> = decisions
        .points
        .iter()
        .flat_map(|p| p.arrivals.iter())
        .flat_map(|a| [&a.left, &a.right, &a.straight])
        .filter_map(|e| match e.as_ref()?.target {
            occupancy_map::decisions::Target::Goal { x_m, y_m } => Some((x_m, y_m)),
            _ => None,
        })
        .collect();
    for seed in 0..12 {
        let s = eval::demo::draw_on_map(&template, &yaml, &map, &decisions, seed).unwrap();
        assert!(
            s.check_walks_on(&yaml).is_ok(),
            "the drawn walk names its map: {:?}",
            s.map
        );
        assert_eq!(
            map.at(s.start.x, s.start.y),
            occupancy_map::Cell::Free,
            "{seed}: start"
        );
        let turns = &s.route.as_ref().unwrap().turns;
        assert!((1..=3).contains(&turns.len()), "{seed}: {turns:?}");
        // The person's script placed on the file's points walks to the destination.
        let script = s.turn_script(&decisions).unwrap();
        assert!(script.is_some(), "{seed}: a script");
        let first = decisions
            .first_ahead(&map, s.start.x, s.start.y, s.start.yaw_rad)
            .expect("a point ahead of the start");
        let mut remaining: Vec<_> = turns.iter().collect();
        let end = decisions
            .walk((s.start.x, s.start.y), first, |id| {
                match remaining.iter().position(|t| t.point == id) {
                    Some(i) => match remaining.remove(i).side {
                        sim::leash::Side::Left => occupancy_map::decisions::Choice::Left,
                        sim::leash::Side::Right => occupancy_map::decisions::Choice::Right,
                    },
                    None => occupancy_map::decisions::Choice::Straight,
                }
            })
            .unwrap_or_else(|e| panic!("{seed}: {e}"));
        let d = s.destination.as_ref().unwrap();
        assert_eq!(
            decisions.position(*end.last().unwrap()),
            Some((d.x, d.y)),
            "{seed}: the walk ends at the destination"
        );
        assert!(
            goals.iter().any(|g| (g.0 - d.x).hypot(g.1 - d.y) < 1e-9),
            "{seed}: destination ({}, {}) is one of the file's goals",
            d.x,
            d.y
        );
        assert!(
            s.tugs.is_empty() && s.pushes.is_empty(),
            "no scripted hallway tugs"
        );
    }
}
