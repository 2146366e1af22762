//! PPO's parts against answers worked out by hand, and the trained networks' file against the
//! run-time controller that will load it.

use candle_core::{Device, Tensor};
use locomotion::policy::LearnedPolicy;
use train::ppo::{
    adapt_learning_rate, gae, gaussian_entropy, gaussian_log_prob, save, scalar, surrogate_loss,
    value_loss, ActorCritic, PpoConfig,
};

#[test]
fn gae_matches_the_recursion_by_hand_and_stops_at_episode_ends() {
    let (g, l) = (0.9, 0.5);
    let r = [1.0, 0.0, 2.0];
    let v = [0.5, 0.2, 0.1];
    // No episode end: bootstrapped from the last value 0.3.
    let (adv, ret) = gae(&r, &v, &[false, false, false], 0.3, g, l);
    let d2 = 2.0 + g * 0.3 - 0.1;
    let d1 = 0.0 + g * 0.1 - 0.2;
    let d0 = 1.0 + g * 0.2 - 0.5;
    let a2 = d2;
    let a1 = d1 + g * l * a2;
    let a0 = d0 + g * l * a1;
    for (x, y) in adv.iter().zip([a0, a1, a2]) {
        assert!((x - y).abs() < 1e-12, "{adv:?}");
    }
    assert!((ret[0] - (a0 + 0.5)).abs() < 1e-12);
    // The episode ends after step 1: step 1 does not look at step 2.
    let (adv, _) = gae(&r, &v, &[false, true, false], 0.3, g, l);
    assert!((adv[1] - (0.0 - 0.2)).abs() < 1e-12, "{adv:?}");
    assert!((adv[0] - ((1.0 + g * 0.2 - 0.5) + g * l * adv[1])).abs() < 1e-12);
}

#[test]
fn the_learning_rate_follows_the_kl() {
    assert_eq!(adapt_learning_rate(1e-3, 0.05, 0.01), 1e-3 / 1.5);
    assert_eq!(adapt_learning_rate(1e-3, 0.001, 0.01), 1.5e-3);
    assert_eq!(adapt_learning_rate(1e-3, 0.01, 0.01), 1e-3);
    assert_eq!(adapt_learning_rate(1e-2, 0.0001, 0.01), 1e-2, "capped");
    assert_eq!(adapt_learning_rate(1e-5, 1.0, 0.01), 1e-5, "floored");
    assert_eq!(
        adapt_learning_rate(1e-3, 1.0, 0.0),
        1e-3,
        "fixed without a target"
    );
    let d = PpoConfig::default();
    assert_eq!(
        (d.clip, d.gamma, d.lambda, d.epochs, d.minibatches),
        (0.2, 0.99, 0.95, 5, 4)
    );
}

#[test]
fn the_losses_clip_as_ppo_does() {
    let dev = Device::Cpu;
    let t = |v: &[f32]| Tensor::new(v, &dev).unwrap();
    // A ratio beyond 1 + clip earns no more than the clipped ratio on a positive advantage;
    // below 1 - clip, a negative advantage costs the unclipped (larger) amount.
    let loss = scalar(&surrogate_loss(&t(&[1.5]), &t(&[2.0]), 0.2).unwrap()).unwrap();
    assert!((loss - (-2.0 * 1.2)).abs() < 1e-6, "{loss}");
    let loss = scalar(&surrogate_loss(&t(&[0.5]), &t(&[-1.0]), 0.2).unwrap()).unwrap();
    assert!((loss - 0.8).abs() < 1e-6, "{loss}");
    // Value: a new value far from the old one is judged at its clipped place when worse.
    let v = scalar(&value_loss(&t(&[2.0]), &t(&[0.0]), &t(&[2.0]), 0.2, true).unwrap()).unwrap();
    assert!((v - (2.0f64 - 0.2).powi(2)).abs() < 1e-5, "{v}");
    let v = scalar(&value_loss(&t(&[2.0]), &t(&[0.0]), &t(&[2.0]), 0.2, false).unwrap()).unwrap();
    assert!(v.abs() < 1e-9);
    // Gaussian log-density and entropy in closed form.
    let mean = Tensor::new(&[[0.0f32; 12]], &dev).unwrap();
    let a = Tensor::new(&[[1.0f32; 12]], &dev).unwrap();
    let log_std = Tensor::new(&[0.0f32; 12], &dev).unwrap();
    let lp = gaussian_log_prob(&a, &mean, &log_std)
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()[0] as f64;
    let want = 12.0 * (-0.5 - 0.5 * (2.0 * std::f64::consts::PI).ln());
    assert!((lp - want).abs() < 1e-4, "{lp} vs {want}");
    let h = scalar(&gaussian_entropy(&log_std).unwrap()).unwrap();
    assert!((h - 12.0 * (0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln())).abs() < 1e-4);
}

#[test]
fn the_saved_networks_run_the_same_in_the_controller() {
    let dev = Device::Cpu;
    let ac = ActorCritic::new(7, 1.0, &dev).unwrap();
    let dir = std::env::temp_dir().join(format!("se-ppo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("policy.safetensors");
    save(&ac, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let runtime =
        LearnedPolicy::from_safetensors(&bytes, [0.0; 12]).expect("the controller loads it");
    let obs: Vec<f32> = (0..48).map(|i| ((i as f32) * 0.37).sin()).collect();
    let x = Tensor::from_vec(obs.clone(), (1, 48), &dev).unwrap();
    let ours = ac.actor.forward(&x).unwrap().to_vec2::<f32>().unwrap()[0].clone();
    let theirs = runtime.actor.forward(&obs);
    assert_eq!(ours.len(), 12);
    for (a, b) in ours.iter().zip(&theirs) {
        assert!((a - b).abs() < 1e-4, "{ours:?} vs {theirs:?}");
    }
    let x = Tensor::from_vec(obs[..42].to_vec(), (1, 42), &dev).unwrap();
    let ours = ac
        .velocity_estimator
        .forward(&x)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap()[0]
        .clone();
    let theirs = runtime.velocity_estimator.forward(&obs[..42]);
    for (a, b) in ours.iter().zip(&theirs) {
        assert!((a - b).abs() < 1e-4, "{ours:?} vs {theirs:?}");
    }
    let v = ac
        .critic
        .forward(&Tensor::from_vec(obs, (1, 48), &dev).unwrap())
        .unwrap();
    assert_eq!(v.dims(), &[1, 1]);
    assert_eq!(ac.log_std.to_vec1::<f32>().unwrap(), vec![0.0; 12]);
}

#[test]
fn the_ppo_table_holds_the_papers_defaults_and_names_bad_values() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let file: PpoConfig = stack_config::load(&root.join("config/train/ppo.toml")).unwrap();
    assert_eq!(file, PpoConfig::default());
    let dir = std::env::temp_dir().join(format!("seeing-eye-ppo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (text, key) in [
        ("gamma = 1.5", "gamma"),
        ("minibatches = 0", "minibatches"),
        ("learning_rat = 1e-3", "learning_rat"),
    ] {
        let p = dir.join("ppo.toml");
        std::fs::write(&p, text).unwrap();
        let err = stack_config::load::<PpoConfig>(&p).unwrap_err().to_string();
        assert!(
            err.contains(key) && err.contains("ppo.toml"),
            "{text}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
