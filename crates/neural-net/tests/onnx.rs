//! ONNX loading, checked against onnx's reference evaluator (the expected outputs in
//! tests/data/onnx_expected.json come from `onnx.reference`, written by
//! tests/data/make_onnx.py), never against our own forward pass.

use std::path::PathBuf;

use neural_net::onnx::OnnxError;
use neural_net::Mlp;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn check_against_reference(name: &str, dims: &[usize]) {
    let bytes = std::fs::read(data(&format!("{name}.onnx"))).unwrap();
    let mlp = Mlp::from_onnx(&bytes, dims).unwrap();
    let expected: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data("onnx_expected.json")).unwrap()).unwrap();
    let case = &expected[name];
    let inputs = case["inputs"].as_array().unwrap();
    let outputs = case["outputs"].as_array().unwrap();
    assert_eq!(inputs.len(), outputs.len());
    for (x, y) in inputs.iter().zip(outputs) {
        let x: Vec<f32> = x
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let got = mlp.forward(&x);
        let want: Vec<f64> = y
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (f64::from(*g) - w).abs() < 1e-5,
                "{name}: input {x:?}: got {got:?}, onnx reference {want:?}"
            );
        }
    }
}

#[test]
fn gemm_export_matches_the_onnx_reference_evaluator() {
    check_against_reference("gemm_elu", &[3, 4, 2]);
}

#[test]
fn matmul_add_export_with_constants_matches_the_onnx_reference_evaluator() {
    check_against_reference("matmul_add", &[3, 5, 4, 2]);
}

#[test]
fn wrong_layer_sizes_are_named() {
    let bytes = std::fs::read(data("gemm_elu.onnx")).unwrap();
    match Mlp::from_onnx(&bytes, &[48, 512, 256, 128, 12]) {
        Err(OnnxError::Shape { found, expected }) => {
            assert_eq!(found, vec![3, 4, 2]);
            assert_eq!(expected, vec![48, 512, 256, 128, 12]);
        }
        other => panic!("expected a shape error, got {other:?}"),
    }
}

#[test]
fn unsupported_operator_is_refused_naming_the_node() {
    let bytes = std::fs::read(data("relu.onnx")).unwrap();
    let e = Mlp::from_onnx(&bytes, &[3, 4, 2]).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("act1") && text.contains("Relu"),
        "error should name the node and operator: {text}"
    );
}

#[test]
fn truncated_and_garbage_files_are_errors_not_panics() {
    let bytes = std::fs::read(data("matmul_add.onnx")).unwrap();
    for cut in [1, 7, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            Mlp::from_onnx(&bytes[..cut], &[3, 5, 4, 2]).is_err(),
            "cut at {cut}"
        );
    }
    assert!(Mlp::from_onnx(b"not an onnx file at all", &[3, 4, 2]).is_err());
    assert!(Mlp::from_onnx(&[], &[3, 4, 2]).is_err());
    // A safetensors file is not ONNX either.
    let mut st = Vec::new();
    st.extend_from_slice(&8u64.to_le_bytes());
    st.extend_from_slice(b"{}      ");
    assert!(Mlp::from_onnx(&st, &[3, 4, 2]).is_err());
}

/// Found by `stack-tests/tests/fuzz_inputs.rs` (SEEING_EYE_FUZZ_CASES=20000, seed 7): a tensor whose
/// dimensions multiply past usize panicked in the loader; it is an error naming the tensor.
#[test]
fn a_shape_that_overflows_is_an_error_not_a_panic() {
    let bytes = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/fuzz-shape-overflow.onnx"),
    )
    .unwrap();
    let e = neural_net::Mlp::from_onnx(&bytes, &[3, 4, 2]).unwrap_err();
    assert!(e.to_string().contains("shape"), "{e}");
}
