//! Every input refusal of the fitter names its field and says what to do (issue 3).

use gncvt::error::ValidationError;
use gncvt::fit::input::{BenchRow, COLUMNS, MAX_ROWS};
use gncvt::fit::{
    FitError, FitRequest, ModelChoice, bench, fit_csv, fit_operating_points, fit_rows,
};

fn point(r: f64, f: f64, w: f64) -> Vec<BenchRow> {
    bench::operating_point_rows(r, f, w, 7)
}

/// A minimal tableable dataset: two ratios × two forces.
fn small() -> Vec<BenchRow> {
    [
        (0.4, 5_000.0),
        (0.4, 8_000.0),
        (2.3, 5_000.0),
        (2.3, 8_000.0),
    ]
    .iter()
    .flat_map(|&(r, f)| point(r, f, 150.0))
    .collect()
}

/// The validation error inside a fit error (any other kind fails the test).
fn invalid(e: FitError) -> ValidationError {
    match e {
        FitError::Invalid(v) => v,
        other => panic!("expected a validation error, got `{other}`"),
    }
}

fn csv_err(text: &str) -> ValidationError {
    invalid(fit_csv(text, ModelChoice::Auto).unwrap_err())
}

fn rows_err(rows: &[BenchRow]) -> ValidationError {
    invalid(fit_rows(rows, ModelChoice::Auto).unwrap_err())
}

fn point_err(rows: &[BenchRow]) -> ValidationError {
    invalid(fit_operating_points(rows, ModelChoice::Auto).unwrap_err())
}

fn assert_err(e: &ValidationError, field: &str, words: &[&str]) {
    assert_eq!(e.field, field, "{e}");
    for w in words {
        assert!(e.message.contains(w), "`{e}` should mention `{w}`");
    }
}

#[test]
fn columns_may_come_in_any_order_with_extras() {
    let rows = small();
    let mut text = String::from(
        "comment,force_sec_n,torque_sec_nm,torque_pri_nm,omega_sec_rad_s,omega_pri_rad_s,ratio_geometric\n",
    );
    for r in &rows {
        text.push_str(&format!(
            "bench A,{},{},{},{},{},{}\n",
            r.force_sec_n,
            r.torque_sec_nm,
            r.torque_pri_nm,
            r.omega_sec_rad_s,
            r.omega_pri_rad_s,
            r.ratio_geometric
        ));
    }
    let doc = fit_csv(&text, ModelChoice::Tanh).unwrap();
    assert_eq!(doc.operating_points.len(), 4);
    assert_eq!(doc, fit_rows(&rows, ModelChoice::Tanh).unwrap());
}

#[test]
fn missing_and_misspelled_columns_are_named_with_a_suggestion() {
    let text = bench::to_csv(&small())
        .replacen("torque_sec_nm", "Torque_Sec_Nm", 1)
        .replacen(",force_sec_n", ",pressure_bar", 1);
    let e = csv_err(&text);
    assert_err(
        &e,
        "columns",
        &[
            "missing torque_sec_nm (found `Torque_Sec_Nm`: did you mean torque_sec_nm?)",
            "force_sec_n",
        ],
    );
    assert!(!e.message.contains("pressure_bar"), "{e}");
    assert!(e.message.contains(&COLUMNS.join(", ")));
    assert_err(&csv_err(""), "columns", &["no header row"]);
}

#[test]
fn bad_cells_name_row_and_column() {
    let csv = bench::to_csv(&small());
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let set = |lines: &[String], row: usize, col: usize, v: &str| {
        let mut l = lines.to_vec();
        let mut cells: Vec<&str> = l[row - 1].split(',').collect();
        cells[col] = v;
        l[row - 1] = cells.join(",");
        l.join("\n")
    };
    assert_err(
        &csv_err(&set(&lines, 14, 4, "12,5")),
        "csv row 14",
        &["has 7 fields, the header has 6"],
    );
    assert_err(
        &csv_err(&set(&lines, 14, 4, "n/a")),
        "csv row 14, column torque_sec_nm",
        &["is not a number: `n/a`"],
    );
    assert_err(
        &csv_err(&set(&lines, 9, 3, "NaN")),
        "csv row 9, column torque_pri_nm",
        &["must be a finite number, got NaN"],
    );
    assert_err(
        &csv_err(&set(&lines, 9, 2, "inf")),
        "csv row 9, column omega_sec_rad_s",
        &["finite", "inf"],
    );
    assert_err(
        &csv_err(&set(&lines, 30, 1, "0")),
        "csv row 30, column omega_pri_rad_s",
        &["must be positive, got 0"],
    );
    assert_err(
        &csv_err(&set(&lines, 31, 5, "-5000")),
        "csv row 31, column force_sec_n",
        &["must be positive, got -5000"],
    );
    assert_err(
        &csv_err(&set(&lines, 32, 0, "-0.4")),
        "csv row 32, column ratio_geometric",
        &["must be positive"],
    );
    lines.truncate(1);
    assert_err(
        &csv_err(&lines.join("\n")),
        "csv",
        &["holds no measurements"],
    );
}

#[test]
fn json_rows_are_named_by_index() {
    let mut rows = small();
    rows[12].omega_sec_rad_s = -1.0;
    assert_err(
        &rows_err(&rows),
        "measurements[12].omega_sec_rad_s",
        &["must be positive, got -1"],
    );
    rows[12].omega_sec_rad_s = 60.0;
    rows[12].torque_sec_nm = f64::INFINITY;
    assert_err(
        &rows_err(&rows),
        "measurements[12].torque_sec_nm",
        &["finite"],
    );
    assert_err(&rows_err(&[]), "measurements", &["holds no measurements"]);
}

#[test]
fn row_and_operating_point_counts_are_bounded() {
    let one = small()[0];
    let e = rows_err(&vec![one; MAX_ROWS + 1]);
    assert_err(&e, "measurements", &["more than 200000 rows"]);
    let text = format!(
        "{}\n{}",
        COLUMNS.join(","),
        "1,100,99,10,10,5000\n".repeat(MAX_ROWS + 1)
    );
    assert_err(&csv_err(&text), "csv", &["more than 200000 rows"]);
    // 600 distinct clamp forces of 12 samples each: too many operating points.
    let rows: Vec<BenchRow> = (0..600)
        .flat_map(|k| {
            vec![
                BenchRow {
                    force_sec_n: 1_000.0 + 100.0 * k as f64,
                    ..one
                };
                12
            ]
        })
        .collect();
    assert_err(
        &rows_err(&rows),
        "operating_points",
        &["number 600, at most 500"],
    );
}

#[test]
fn too_few_points_per_operating_point() {
    let mut rows = small();
    rows.extend(point(1.0, 5_000.0, 150.0).into_iter().step_by(5));
    assert_err(
        &rows_err(&rows),
        "operating_points[r_G=1, F_sec=5000, w_pri=150]",
        &["has 10 samples, at least 12"],
    );
}

#[test]
fn sweep_without_micro_slip_is_refused() {
    // Only slips above about 0.7 %: mu_eff never below half its top.
    let rows: Vec<BenchRow> = point(1.0, 8_000.0, 225.0).into_iter().skip(26).collect();
    let e = point_err(&rows);
    assert_err(
        &e,
        "operating_points[r_G=1, F_sec=8000, w_pri=225]",
        &["in micro-slip", "extend the sweep towards zero slip"],
    );
}

#[test]
fn sweep_without_saturation_is_refused() {
    // Low saturates at 2.5 %; a sweep to about 1.5 % has not levelled off.
    let rows: Vec<BenchRow> = point(0.4, 8_000.0, 225.0).into_iter().take(36).collect();
    let e = point_err(&rows);
    assert_err(
        &e,
        "operating_points[r_G=0.4, F_sec=8000, w_pri=225]",
        &["in saturation", "extend the sweep to larger slip"],
    );
}

#[test]
fn micro_slip_must_rise_with_slip() {
    // Secondary torque of the wrong sign for a primary-driven sweep.
    let rows: Vec<BenchRow> = point(1.0, 8_000.0, 225.0)
        .into_iter()
        .map(|r| BenchRow {
            torque_sec_nm: -r.torque_sec_nm,
            ..r
        })
        .collect();
    let e = point_err(&rows);
    assert_err(
        &e,
        "operating_points[r_G=1, F_sec=8000, w_pri=225]",
        &["does not grow with slip"],
    );
}

#[test]
fn ratio_outside_the_variator_range_is_refused() {
    let rows: Vec<BenchRow> = point(1.0, 8_000.0, 225.0)
        .into_iter()
        .map(|r| BenchRow {
            ratio_geometric: 2.6,
            ..r
        })
        .collect();
    let e = point_err(&rows);
    assert_err(
        &e,
        "operating_points[r_G=2.6, F_sec=8000, w_pri=225].ratio_geometric",
        &["outside the variator's ratio range 0.38–2.3"],
    );
}

#[test]
fn tables_need_two_ratios_and_two_forces_per_ratio() {
    let one_ratio: Vec<BenchRow> = [5_000.0, 8_000.0]
        .iter()
        .flat_map(|&f| point(1.0, f, 150.0))
        .collect();
    assert_err(
        &rows_err(&one_ratio),
        "ratio_geometric",
        &["has one value (1)", "2 or more ratios"],
    );
    let mut rows = small();
    rows.extend(point(1.0, 5_000.0, 150.0));
    rows.extend(point(1.0, 5_000.0, 300.0));
    assert_err(
        &rows_err(&rows),
        "operating_points[r_G=1]",
        &["one clamping force (5000 N)", "2 or more per ratio"],
    );
}

#[test]
fn model_names_parse_and_json_requests_reject_unknown_fields() {
    assert_eq!("magic".parse::<ModelChoice>().unwrap(), ModelChoice::Magic);
    let e = "spline".parse::<ModelChoice>().unwrap_err();
    assert_err(&e, "model", &["auto, tanh, exp, magic", "`spline`"]);
    let req: FitRequest =
        serde_json::from_value(serde_json::json!({"measurements": small()})).unwrap();
    assert_eq!(req.model, ModelChoice::Auto);
    assert!(
        serde_json::from_value::<FitRequest>(
            serde_json::json!({"measurements": [], "modle": "tanh"})
        )
        .is_err()
    );
    let row = serde_json::json!({"ratio_geometric": 1.0, "omega_pri_rad_s": 1.0, "omega_sec_rad_s": 1.0,
        "torque_pri_nm": 1.0, "torque_sec_nm": 1.0, "force_sec_n": 1.0, "extra": 2});
    assert!(serde_json::from_value::<BenchRow>(row).is_err());
}

#[test]
fn a_column_of_zeros_is_named() {
    // Regression: an all-zero torque_pri_nm used to fit with r_torque 0 and eta_max null.
    for column in ["torque_pri_nm", "torque_sec_nm"] {
        let zeroed: Vec<BenchRow> = small()
            .into_iter()
            .map(|r| match column {
                "torque_pri_nm" => BenchRow {
                    torque_pri_nm: 0.0,
                    ..r
                },
                _ => BenchRow {
                    torque_sec_nm: 0.0,
                    ..r
                },
            })
            .collect();
        assert_err(
            &csv_err(&bench::to_csv(&zeroed)),
            &format!("csv column {column}"),
            &["is zero in every row", "comes from it"],
        );
        assert_err(
            &rows_err(&zeroed),
            &format!("measurements[*].{column}"),
            &["is zero in every row"],
        );
    }
}

#[test]
fn a_swept_quantity_that_does_not_vary_is_named() {
    let field = "operating_points[r_G=0.4, F_sec=5000, w_pri=150]";
    let set = |f: fn(&mut BenchRow)| {
        let mut rows = small();
        rows.iter_mut().for_each(f);
        rows_err(&rows)
    };
    assert_err(
        &set(|r| r.torque_pri_nm = 10.0),
        &format!("{field}.torque_pri_nm"),
        &["is 10 in all 48 samples", "must vary it", "Eq. 9"],
    );
    assert_err(
        &set(|r| r.torque_sec_nm = 10.0),
        &format!("{field}.torque_sec_nm"),
        &["is 10 in all 48 samples", "mu_eff"],
    );
    assert_err(
        &set(|r| r.omega_sec_rad_s = 60.0),
        &format!("{field}.omega_sec_rad_s"),
        &["is 60 in all 48 samples", "slip"],
    );
    // Zero in one operating point only: the dataset-wide check passes, the sweep's does not.
    let mut rows = small();
    rows.iter_mut().take(48).for_each(|r| r.torque_pri_nm = 0.0);
    assert_err(
        &rows_err(&rows),
        &format!("{field}.torque_pri_nm"),
        &["is 0 in all 48 samples"],
    );
}

#[test]
fn primary_torque_must_rise_with_the_secondary() {
    let rows: Vec<BenchRow> = small()
        .into_iter()
        .map(|r| BenchRow {
            torque_pri_nm: -r.torque_pri_nm,
            ..r
        })
        .collect();
    assert_err(
        &rows_err(&rows),
        "operating_points[r_G=0.4, F_sec=5000, w_pri=150].torque_pri_nm",
        &["does not rise with torque_sec_nm", "Eq. 9 slope r_T = -"],
    );
}

/// A sweep that passes validation but whose speed ratio takes three values: too few for the
/// magic formula's five parameters with `r_w0`.
fn three_ratio_levels() -> Vec<BenchRow> {
    point(1.0, 8_000.0, 225.0)
        .into_iter()
        .enumerate()
        .map(|(k, r)| BenchRow {
            omega_sec_rad_s: r.omega_pri_rad_s
                * match k {
                    0..12 => 0.9995,
                    12..36 => 0.98,
                    _ => 0.94,
                },
            ..r
        })
        .collect()
}

#[test]
fn a_fit_that_does_not_converge_is_a_fit_failure_not_a_validation_error() {
    let rows = three_ratio_levels();
    let e = fit_operating_points(&rows, ModelChoice::Magic).unwrap_err();
    let FitError::NoConvergence {
        operating_point,
        failures,
    } = &e
    else {
        panic!("expected no convergence, got `{e}`");
    };
    assert_eq!(
        operating_point,
        "operating_points[r_G=1, F_sec=8000, w_pri=225]"
    );
    assert_eq!(failures.len(), 1);
    assert_eq!(
        e.to_string(),
        "no traction family could be fitted at operating_points[r_G=1, F_sec=8000, w_pri=225] \
         (magic: the parameters are not identifiable from these data (JᵀJ is singular))"
    );
    // `auto` still fits the point with the families that converge.
    let fit = &fit_operating_points(&rows, ModelChoice::Auto).unwrap()[0];
    assert_eq!(fit.failed.len(), 1);

    let api = gncvt::api::ApiError::from(e.clone());
    assert_eq!(api.status(), 422);
    let body = api.body().error;
    assert_eq!((body.code, body.field), ("fit_failed", None));
    assert_eq!(body.message, e.to_string());
    let api = gncvt::api::ApiError::from(FitError::from(ValidationError::new("model", "bad")));
    assert_eq!(api.code(), "validation_failed");
}

#[test]
fn the_cli_exits_1_for_a_failed_fit_and_2_for_bad_input() {
    use std::io::Write;
    let run = |csv: String| {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_gncvt"))
            .args(["fit", "--input", "-", "--model", "magic"])
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        child
            .stdin
            .take()
            .unwrap()
            .write_all(csv.as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        (out.status.code(), String::from_utf8(out.stderr).unwrap())
    };
    let mut rows = small();
    rows.extend(three_ratio_levels());
    let (code, stderr) = run(bench::to_csv(&rows));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("no traction family could be fitted"),
        "{stderr}"
    );
    rows.iter_mut().for_each(|r| r.torque_pri_nm = 0.0);
    let (code, stderr) = run(bench::to_csv(&rows));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("csv column torque_pri_nm"), "{stderr}");
}

/// `rows` as the same sweep with the secondary driving: slip `-s` for `s` (the speed ratio
/// mirrored about `r_G`), the torques reversed about the loss (Eq. 9 with the same `T_loss`).
fn secondary_driving(rows: &[BenchRow]) -> Vec<BenchRow> {
    rows.iter()
        .map(|r| {
            let no_slip = r.ratio_geometric * r.omega_pri_rad_s;
            let loss = r.torque_pri_nm - r.ratio_geometric * r.torque_sec_nm;
            BenchRow {
                omega_sec_rad_s: 2.0 * no_slip - r.omega_sec_rad_s,
                torque_sec_nm: -r.torque_sec_nm,
                torque_pri_nm: -r.ratio_geometric * r.torque_sec_nm + loss,
                ..*r
            }
        })
        .collect()
}

#[test]
fn a_sweep_at_negative_slip_gives_the_table_its_whole_curve() {
    // The families are odd in the slip and the simulator reads its table at |s|: a sweep
    // with the secondary driving measures the same curve. Its table used to end at the
    // largest positive slip (none: the fit failed) or, mixed with a few positive samples,
    // hold the curve's value there, 20-59 % below the fitted mu_max.
    let driving = fit_rows(&small(), ModelChoice::Tanh).unwrap();
    let rows = secondary_driving(&small());
    let coasting = fit_rows(&rows, ModelChoice::Tanh).unwrap();
    // Mixed: the first quarter of every sweep (its smallest slips) at positive slip.
    let mixed: Vec<BenchRow> = small()
        .chunks(48)
        .zip(rows.chunks(48))
        .flat_map(|(pos, neg)| {
            let k = pos.len() / 4;
            pos[..k]
                .iter()
                .chain(&neg[k..])
                .copied()
                .collect::<Vec<_>>()
        })
        .collect();
    let mixed = fit_rows(&mixed, ModelChoice::Tanh).unwrap();
    let table_top = |d: &gncvt::fit::FitDocument| -> Vec<f64> {
        d.tables
            .mu_eff
            .mu_eff
            .iter()
            .map(|row| *row.last().unwrap())
            .collect()
    };
    for doc in [&coasting, &mixed] {
        let (a, b) = (&doc.tables.mu_eff.slip, &driving.tables.mu_eff.slip);
        assert_eq!(a.len(), b.len());
        assert!(
            (a.last().unwrap() - b.last().unwrap()).abs() < 1e-4,
            "{a:?}"
        );
        for (a, b) in table_top(doc).iter().zip(table_top(&driving)) {
            assert!((a / b - 1.0).abs() < 0.01, "{a} against {b}");
        }
        for p in &doc.operating_points {
            let s_max = p.curve.slip.last().unwrap();
            assert!(
                *s_max > 0.05 && p.curve.slip[0] >= 0.0,
                "{:?}",
                p.curve.slip
            );
            assert!(p.chosen.mu_max > 0.085 && p.chosen.mu_max < 0.11);
        }
    }
}

#[test]
fn a_ratio_label_the_measurements_contradict_is_named() {
    // The labels of Low and OD swapped: the speeds and torques say 2.3 where the label says
    // 0.4 (and the label sets Eq. 12's radius: the rows came out at half and twice mu).
    let rows: Vec<BenchRow> = small()
        .into_iter()
        .map(|r| BenchRow {
            ratio_geometric: if r.ratio_geometric == 0.4 { 2.3 } else { 0.4 },
            ..r
        })
        .collect();
    let e = rows_err(&rows);
    assert_err(
        &e,
        "operating_points[r_G=0.4, F_sec=5000, w_pri=150].ratio_geometric",
        &["no-slip speed ratio w_sec/w_pri of 2.30", "inverse"],
    );
    // Within the band (labels 5 % off the measurement, inside the ratio range) it fits.
    let rows: Vec<BenchRow> = small()
        .into_iter()
        .map(|r| BenchRow {
            ratio_geometric: if r.ratio_geometric == 0.4 {
                0.42
            } else {
                2.3 / 1.05
            },
            ..r
        })
        .collect();
    fit_rows(&rows, ModelChoice::Tanh).unwrap();
}

#[test]
fn channels_in_other_units_are_named_with_the_unit() {
    let scaled = |f: fn(BenchRow) -> BenchRow| small().into_iter().map(f).collect::<Vec<_>>();
    // Torques in kN m: mu_eff 1000x too small.
    let e = rows_err(&scaled(|r| BenchRow {
        torque_pri_nm: r.torque_pri_nm / 1e3,
        torque_sec_nm: r.torque_sec_nm / 1e3,
        ..r
    }));
    assert_err(
        &e,
        "operating_points[r_G=0.4, F_sec=5000, w_pri=150]",
        &["N m", "0.01-1"],
    );
    // Forces in kN: refused at the cell, before they round into one point at 0 N.
    let e = rows_err(&scaled(|r| BenchRow {
        force_sec_n: r.force_sec_n / 1e3,
        ..r
    }));
    assert_err(&e, "measurements[0].force_sec_n", &["200", "kN"]);
    // The primary speed in krpm (two sweeps would merge at 0 rad/s) or in rpm.
    for factor in [
        60.0 / (2.0 * std::f64::consts::PI) / 1e3,
        60.0 / (2.0 * std::f64::consts::PI),
    ] {
        let rows: Vec<BenchRow> = small()
            .into_iter()
            .map(|r| BenchRow {
                omega_pri_rad_s: r.omega_pri_rad_s * factor * 2.0,
                omega_sec_rad_s: r.omega_sec_rad_s * factor * 2.0,
                ..r
            })
            .collect();
        let e = rows_err(&rows);
        assert_err(&e, "measurements[0].omega_pri_rad_s", &["rpm", "10, 2000"]);
    }
}
