//! `train plot` reads a run's CSV and draws a panel per column; bad CSVs are named errors.

use train::plot::{parse, svg, PlotError};

#[test]
fn columns_become_panels_and_nan_values_are_left_out() {
    let csv = "iteration,mean_return,kl\n0,NaN,0.01\n1,2.5,0.02\n2,3.0,0.015\n";
    let cols = parse(csv).unwrap();
    assert_eq!(cols.len(), 2);
    assert_eq!(cols[0].0, "mean_return");
    assert_eq!(cols[0].1, vec![(1.0, 2.5), (2.0, 3.0)]);
    assert_eq!(cols[1].1.len(), 3);
    let s = svg(csv).unwrap();
    assert_eq!(s.matches("<polyline").count(), 2);
    assert!(s.contains(">mean_return<") && s.trim_end().ends_with("</svg>"));
}

#[test]
fn bad_csvs_name_the_line_and_column() {
    assert_eq!(parse(""), Err(PlotError::Empty));
    assert_eq!(parse("a,b\n1,2\n"), Err(PlotError::NoIteration));
    assert!(matches!(
        parse("iteration,kl\n0,0.1\n1\n"),
        Err(PlotError::Width { line: 3, .. })
    ));
    let e = parse("iteration,kl\n0,abc\n").unwrap_err().to_string();
    assert!(
        e.contains("line 2") && e.contains("kl") && e.contains("abc"),
        "{e}"
    );
}
