//! The process's forward pass against candle's own ops on the same weights (an independent
//! implementation: candle's matmul and conv1d), and weight files that must be refused.

use std::collections::HashMap;

use candle_core::{Device, Tensor};
use force_estimator::ForceCnn;
use neural_net::cnn::{tensor_shapes, CONVS, HISTORY};
use neural_net::WeightsError;

fn pseudo(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
        })
        .collect()
}

fn weights(dev: &Device) -> HashMap<String, Tensor> {
    tensor_shapes()
        .into_iter()
        .enumerate()
        .map(|(i, (name, shape))| {
            let n = shape.iter().product();
            let mut v = pseudo(n, i as u64 + 1, 0.3);
            if name == "norm.std" {
                v.iter_mut().for_each(|x| *x = x.abs() + 0.5);
            }
            let t = Tensor::from_vec(v, shape.as_slice(), dev).unwrap();
            (name, t)
        })
        .collect()
}

fn save(w: &HashMap<String, Tensor>) -> Vec<u8> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path =
        std::env::temp_dir().join(format!("fe-forward-{}-{k}.safetensors", std::process::id()));
    candle_core::safetensors::save(w, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    bytes
}

/// candle's version: x [1, 25, 42].
fn candle_forward(w: &HashMap<String, Tensor>, x: &Tensor) -> Vec<f32> {
    let lin = |x: &Tensor, name: &str| -> Tensor {
        let wt = w[&format!("{name}.weight")].t().unwrap();
        x.broadcast_matmul(&wt)
            .unwrap()
            .broadcast_add(&w[&format!("{name}.bias")])
            .unwrap()
    };
    let x = &x
        .broadcast_sub(&w["norm.mean"])
        .unwrap()
        .broadcast_div(&w["norm.std"])
        .unwrap();
    let mut h = lin(x, "embed")
        .elu(1.0)
        .unwrap()
        .transpose(1, 2)
        .unwrap()
        .contiguous()
        .unwrap();
    for (i, (_, stride)) in CONVS.iter().enumerate() {
        let k = &w[&format!("conv{}.weight", i + 1)];
        let b = w[&format!("conv{}.bias", i + 1)]
            .reshape((1, 32, 1))
            .unwrap();
        h = h
            .conv1d(k, 0, *stride, 1, 1)
            .unwrap()
            .broadcast_add(&b)
            .unwrap()
            .elu(1.0)
            .unwrap();
    }
    let h = h.squeeze(2).unwrap();
    lin(&h, "head")
        .squeeze(0)
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()
}

#[test]
fn forward_matches_candle_on_the_same_weights() {
    let dev = Device::Cpu;
    let w = weights(&dev);
    let cnn = ForceCnn::from_safetensors(&save(&w)).unwrap();
    for seed in 0..5u64 {
        let xs = pseudo(HISTORY * 42, 100 + seed, 2.0);
        let window: [[f32; 42]; HISTORY] =
            core::array::from_fn(|t| core::array::from_fn(|j| xs[t * 42 + j]));
        let ours = cnn.forward(&window);
        let x = Tensor::from_vec(xs, (1, HISTORY, 42), &dev).unwrap();
        let theirs = candle_forward(&w, &x);
        for k in 0..3 {
            assert!(
                (ours[k] - theirs[k]).abs() < 1e-4 * (1.0 + theirs[k].abs()),
                "seed {seed}: ours {ours:?}, candle {theirs:?}"
            );
        }
        assert!(
            ours.iter().any(|v| v.abs() > 1e-3),
            "a degenerate test: {ours:?}"
        );
    }
}

#[test]
fn missing_and_misshapen_tensors_are_named() {
    let dev = Device::Cpu;
    let mut w = weights(&dev);
    w.remove("conv2.bias");
    match ForceCnn::from_safetensors(&save(&w)) {
        Err(WeightsError::Missing(n)) => assert_eq!(n, "conv2.bias"),
        other => panic!("expected a missing tensor, got {:?}", other.err()),
    }
    let mut w = weights(&dev);
    w.insert(
        "head.weight".into(),
        Tensor::zeros((2, 32), candle_core::DType::F32, &dev).unwrap(),
    );
    match ForceCnn::from_safetensors(&save(&w)) {
        Err(WeightsError::Shape { name, found, .. }) => {
            assert_eq!(name, "head.weight");
            assert_eq!(found, vec![2, 32]);
        }
        other => panic!("expected a shape error, got {:?}", other.err()),
    }
    assert!(matches!(
        ForceCnn::from_safetensors(b"garbage"),
        Err(WeightsError::Format(_))
    ));
}
