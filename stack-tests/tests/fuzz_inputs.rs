//! No input makes a parser panic: every loader of the stack's files and packets meets
//! `fuzz_input::cases()` broken variants of valid inputs (1,500 each by default;
//! `SEEING_EYE_FUZZ_CASES=N` for a longer run) and must answer each with a value or an error,
//! and an error about a file must name the file. A failing input is saved under
//! `target/fuzz-crashes/` to be kept as a regression test below.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use fuzz_input::{any_error, binary, check, textual};
use stack_tests::TempDir;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(repo().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// A judge for file loaders: the error names the file.
fn names(file: &Path) -> impl Fn(&str) -> Result<(), String> + '_ {
    move |e: &str| {
        let name = file.file_name().unwrap().to_string_lossy();
        if e.contains(name.as_ref()) {
            Ok(())
        } else {
            Err(format!("`{e}` does not name {name}"))
        }
    }
}

/// Every config file the processes and tools load, through the one loader they use.
#[test]
fn config_files_never_panic_and_errors_name_the_file() {
    fn target<T: serde::de::DeserializeOwned + ipc_runtime::config::Validate>(rel: &str) {
        let path = repo().join(rel);
        let parse = |b: &[u8]| {
            let text = String::from_utf8_lossy(b);
            ipc_runtime::config::parse::<T>(&path, &text)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        check(rel, &[read(rel)], &mut textual, &parse, &names(&path));
    }
    // The stack configs name binaries, which validation looks for: stand-ins on PATH, so
    // that the seeds validate whether or not the workspace's binaries are built.
    let bin_dir = TempDir::new("fuzz-bin");
    let bin = bin_dir.0.clone();
    for rel in ["config/sim.toml", "config/hardware.toml"] {
        let text = String::from_utf8(read(rel)).unwrap();
        for line in text.lines() {
            if let Some(name) = line
                .trim()
                .strip_prefix("binary = \"")
                .and_then(|r| r.split('"').next())
            {
                use std::os::unix::fs::PermissionsExt;
                let f = bin.join(name);
                std::fs::write(&f, "#!/bin/sh\n").unwrap();
                std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o755)).unwrap();
            }
        }
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut dirs = vec![bin.clone()];
    dirs.extend(std::env::split_paths(&path));
    // Only this test reads PATH in this binary.
    std::env::set_var("PATH", std::env::join_paths(dirs).unwrap());
    target::<supervisor::config::StackConfig>("config/sim.toml");
    target::<supervisor::config::StackConfig>("config/hardware.toml");
    target::<sim::config::SimConfig>("config/sim/sim.toml");
    target::<planner::config::PlannerConfig>("config/planner.toml");
    target::<intent::node::IntentConfig>("config/intent.toml");
    target::<localisation::config::LocalisationConfig>("config/localisation.toml");
    target::<locomotion::config::LocomotionConfig>("config/locomotion.toml");
    target::<hardware_a1::config::HardwareConfig>("config/hardware/a1.toml");
    target::<sim::scenario::Scenario>("config/scenarios/hallway-demo.toml");
    target::<train::policy_env::PolicyEnvConfig>("config/train/policy.toml");
    target::<train::ppo::PpoConfig>("config/train/ppo.toml");
    target::<viz::config::VizConfig>("config/viz.toml");
    target::<voice::VoiceConfig>("config/voice.toml");
    target::<voice::Phrases>("config/voice/phrases.toml");
    target::<sim::scenario::Scenario>("config/scenarios/office-demo.toml");
}

#[test]
fn urdf_never_panics_and_errors_name_the_file() {
    let path = repo().join("config/robots/a1.urdf");
    let parse = |b: &[u8]| {
        robot_model::RobotModel::from_urdf_str(&String::from_utf8_lossy(b), &path)
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    check(
        "config/robots/a1.urdf",
        &[read("config/robots/a1.urdf")],
        &mut textual,
        &parse,
        &names(&path),
    );
}

/// A small map (so that thousands of loads stay fast) as YAML + PGM (binary P5 and text P2)
/// and PNG, each file mutated in turn.
#[test]
fn maps_never_panic_and_errors_name_the_file() {
    let dir_guard = TempDir::new("fuzz-maps");
    let dir = dir_guard.0.clone();
    let (w, h) = (24usize, 16usize);
    let pixels: Vec<u8> = (0..w * h)
        .map(|i| if i % w == 0 || i / w == 0 { 0 } else { 254 })
        .collect();
    let mut p5 = format!("P5\n# a comment\n{w} {h}\n255\n").into_bytes();
    p5.extend_from_slice(&pixels);
    let p2 = format!(
        "P2\n{w} {h}\n255\n{}\n",
        pixels
            .iter()
            .map(|p| p.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    )
    .into_bytes();
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(Cursor::new(&mut png_bytes), w as u32, h as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(&pixels).unwrap();
    }
    let yaml = |image: &str| {
        format!("image: {image}\nmode: trinary\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    };
    for (image, bytes) in [("map.pgm", &p5), ("text.pgm", &p2), ("map.png", &png_bytes)] {
        let yaml_path = dir.join(format!("{image}.yaml"));
        let image_path = dir.join(image);
        let seed_yaml = yaml(image);
        // The image mutated, the YAML kept.
        let parse_image = |b: &[u8]| {
            std::fs::write(&image_path, b).unwrap();
            std::fs::write(&yaml_path, &seed_yaml).unwrap();
            occupancy_map::OccupancyMap::load(&yaml_path)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        check(
            &format!("map image {image}"),
            &[bytes.clone()],
            &mut binary,
            &parse_image,
            &names(&image_path),
        );
        // The YAML mutated, the image kept: an error names the YAML or the image it points at.
        let parse_yaml = |b: &[u8]| {
            std::fs::write(&image_path, bytes).unwrap();
            std::fs::write(&yaml_path, b).unwrap();
            occupancy_map::OccupancyMap::load(&yaml_path)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        check(
            &format!("map yaml for {image}"),
            &[seed_yaml.clone().into_bytes()],
            &mut textual,
            &parse_yaml,
            &|e: &str| {
                if e.contains(".yaml") || e.contains(image) || e.contains(dir.to_str().unwrap()) {
                    Ok(())
                } else {
                    Err(format!("`{e}` names no file"))
                }
            },
        );
    }
}

#[test]
fn decision_points_never_panic_and_errors_name_the_file() {
    for name in ["hallway", "office"] {
        let map =
            occupancy_map::OccupancyMap::load(&repo().join(format!("maps/{name}.yaml"))).unwrap();
        let rel = format!("maps/{name}.decisions.yaml");
        let path = repo().join(&rel);
        let parse = |b: &[u8]| {
            occupancy_map::decisions::DecisionMap::parse(&path, &String::from_utf8_lossy(b), &map)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        check(&rel, &[read(&rel)], &mut textual, &parse, &names(&path));
    }
}

/// The A1's UDP packets: mutated as they come (the CRC catches most), and mutated with the CRC
/// made right again, so that the field checks behind it are reached too.
#[test]
fn a1_packets_never_panic() {
    use hardware_a1::wire::{crc32, LowCmd, LowState};
    let state = LowState::default().encode().to_vec();
    let cmd = LowCmd::default().encode().to_vec();
    // The CRC is the packet's last word, over every word before it.
    let recrc = |mut b: Vec<u8>| {
        let n = b.len();
        if n >= 8 {
            let c = crc32(&b);
            b[n - 4..].copy_from_slice(&c.to_le_bytes());
        }
        b
    };
    for (name, seed, decode) in [
        (
            "a1 LowState",
            state,
            (&|b: &[u8]| LowState::decode(b).map(|_| ()).map_err(|e| e.to_string()))
                as &dyn Fn(&[u8]) -> Result<(), String>,
        ),
        ("a1 LowCmd", cmd, &|b: &[u8]| {
            LowCmd::decode(b).map(|_| ()).map_err(|e| e.to_string())
        }),
    ] {
        check(name, &[seed.clone()], &mut binary, decode, &any_error);
        check(
            &format!("{name} with its CRC fixed"),
            &[seed],
            &mut |m, input, donor| recrc(m.bytes(input, donor)),
            decode,
            &any_error,
        );
    }
}

/// The weights loaders: the shipped force estimator and policy, mutated.
#[test]
fn weights_never_panic() {
    let fe = read("config/models/force_estimator.safetensors");
    check(
        "force_estimator.safetensors",
        &[fe],
        &mut binary,
        &|b| {
            force_estimator::ForceCnn::from_safetensors(b)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
        &any_error,
    );
    let policy = read("config/models/policy.safetensors");
    let pose = [0.0; 12];
    check(
        "policy.safetensors",
        &[policy],
        &mut binary,
        &|b| {
            locomotion::policy::LearnedPolicy::from_safetensors(b, pose)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
        &any_error,
    );
    // An imported policy (`locomotion --policy ACTOR.onnx`): the exports the loader's own
    // tests check against the ONNX reference evaluator, broken.
    for (file, dims) in [
        ("gemm_elu", &[3usize, 4, 2][..]),
        ("matmul_add", &[3, 5, 4, 2]),
    ] {
        check(
            &format!("{file}.onnx"),
            &[read(&format!("crates/neural-net/tests/data/{file}.onnx"))],
            &mut binary,
            &|b| {
                neural_net::Mlp::from_onnx(b, dims)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            },
            &any_error,
        );
    }
}

/// `record info` on a broken recording: it reads what it can and says what it could not.
#[test]
fn recordings_never_panic_record_info() {
    use ipc_types::{topics, Layout, LowState};
    let mut bytes = Vec::new();
    {
        let mut rec = record::Recorder::new(Cursor::new(&mut bytes)).unwrap();
        rec.add_topic(topics::LOW_STATE.name, LowState::SCHEMA)
            .unwrap();
        let mut m = LowState::default();
        for i in 0..20u64 {
            m.header.seq = i;
            rec.record(topics::LOW_STATE.name, m.as_bytes(), 1_000 + i)
                .unwrap();
        }
        rec.finish().unwrap();
    }
    let complete = record::read_info(&bytes);
    assert!(
        complete.error.is_none() && complete.complete,
        "{:?}",
        complete.error
    );
    check(
        "record info",
        &[bytes],
        &mut binary,
        &|b| {
            let info = record::read_info(b);
            match info.error {
                None => Ok(()),
                Some(e) => Err(e),
            }
        },
        &any_error,
    );
}
