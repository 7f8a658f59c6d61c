//! Bench measurements in (CONTRACT.md "Bench CSV"), validated once at the edge: columns,
//! cells, physical signs, size limits, and the grouping into operating points.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use super::FitError;
use crate::error::{Range, ValidationError};

/// One steady-state bench sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BenchRow {
    /// The blocked-sheave setting `r_G`, a label shared by the samples of an operating point.
    pub ratio_geometric: f64,
    pub omega_pri_rad_s: f64,
    pub omega_sec_rad_s: f64,
    pub torque_pri_nm: f64,
    pub torque_sec_nm: f64,
    pub force_sec_n: f64,
}

/// The bench CSV columns, in the order the dataset writer uses.
pub const COLUMNS: [&str; 6] = [
    "ratio_geometric",
    "omega_pri_rad_s",
    "omega_sec_rad_s",
    "torque_pri_nm",
    "torque_sec_nm",
    "force_sec_n",
];

/// Most rows one fit accepts (the work grows linearly with them).
pub const MAX_ROWS: usize = 200_000;
/// Most operating points one fit accepts.
pub const MAX_OPERATING_POINTS: usize = 500;
/// Fewest samples an operating point needs (the magic formula plus `r_w0` has 5 parameters).
pub const MIN_POINTS: usize = 12;
/// Grouping resolution of the clamping force and of the primary speed (CONTRACT.md).
pub const FORCE_BIN_N: f64 = 100.0;
pub const OMEGA_BIN_RAD_S: f64 = 5.0;
/// The clamping force and primary speed a row may have. At least two grouping bins: below,
/// rows of different settings round into one operating point (forces of 5, 8 and 12, in kN,
/// all became one point at "0 N"; primary speeds in krpm merged two sweeps at "0 rad/s"),
/// and no variator bench clamps below 200 N or spins its primary below 10 rad/s (95 rpm).
/// At most 200 kN and 2000 rad/s (19 000 rpm), several times any automotive variator's.
pub const FORCE_SEC_N: Range = Range::new(2.0 * FORCE_BIN_N, 200_000.0);
pub const OMEGA_PRI_RAD_S: Range = Range::new(2.0 * OMEGA_BIN_RAD_S, 2_000.0);

impl BenchRow {
    fn values(&self) -> [f64; 6] {
        [
            self.ratio_geometric,
            self.omega_pri_rad_s,
            self.omega_sec_rad_s,
            self.torque_pri_nm,
            self.torque_sec_nm,
            self.force_sec_n,
        ]
    }

    fn from_values(v: [f64; 6]) -> Self {
        Self {
            ratio_geometric: v[0],
            omega_pri_rad_s: v[1],
            omega_sec_rad_s: v[2],
            torque_pri_nm: v[3],
            torque_sec_nm: v[4],
            force_sec_n: v[5],
        }
    }
}

/// Where a row came from, for messages: a CSV row as a spreadsheet numbers it (header = 1)
/// or an index into the JSON `measurements` array.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Origin<'a> {
    Csv(&'a [u64]),
    Json,
}

impl Origin<'_> {
    fn cell(&self, row: usize, column: &str) -> String {
        match self {
            Origin::Csv(lines) => format!("csv row {}, column {column}", lines[row]),
            Origin::Json => format!("measurements[{row}].{column}"),
        }
    }

    /// A whole column: `csv column torque_pri_nm`, `measurements[*].torque_pri_nm`.
    fn column(&self, column: &str) -> String {
        match self {
            Origin::Csv(_) => format!("csv column {column}"),
            Origin::Json => format!("measurements[*].{column}"),
        }
    }

    fn whole(&self) -> &'static str {
        match self {
            Origin::Csv(_) => "csv",
            Origin::Json => "measurements",
        }
    }
}

/// Rows read between two looks at the cancel flag (about 2 ms in a release build).
const CANCEL_CHECK_ROWS: usize = 4096;

/// Reads bench CSV text into rows and the spreadsheet row number of each; stops with
/// [`FitError::Cancelled`] within [`CANCEL_CHECK_ROWS`] rows of `cancel` being raised (at the
/// largest size reading takes about 60 ms in a release build, seconds in a debug one).
pub(crate) fn parse_csv(
    text: &str,
    cancel: &AtomicBool,
) -> Result<(Vec<BenchRow>, Vec<u64>), FitError> {
    // Cells are trimmed where they are parsed and one record is reused: trimming whole
    // records and a record per row made reading most of a small fit's time.
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::Headers)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| ValidationError::new("columns", format!("cannot be read: {e}")))?
        .clone();
    if header.iter().all(str::is_empty) {
        return Err(ValidationError::new(
            "columns",
            format!(
                "are missing: the CSV has no header row; expected {}",
                COLUMNS.join(", ")
            ),
        )
        .into());
    }
    let index = column_indices(&header)?;
    let (mut rows, mut lines) = (Vec::new(), Vec::new());
    let mut record = csv::StringRecord::new();
    while reader.read_record(&mut record).map_err(|e| csv_error(&e))? {
        let line = record.position().map_or(0, |p| p.line());
        if rows.len() == MAX_ROWS {
            return Err(too_many_rows("csv").into());
        }
        if rows.len() % CANCEL_CHECK_ROWS == 0 && cancel.load(Ordering::Relaxed) {
            return Err(FitError::Cancelled);
        }
        let mut values = [0.0; 6];
        for (k, (&col, name)) in index.iter().zip(COLUMNS).enumerate() {
            let cell = record[col].trim();
            values[k] = cell.parse().map_err(|_| {
                ValidationError::new(
                    format!("csv row {line}, column {name}"),
                    format!("is not a number: `{cell}`"),
                )
            })?;
        }
        rows.push(BenchRow::from_values(values));
        lines.push(line);
    }
    Ok((rows, lines))
}

fn csv_error(e: &csv::Error) -> ValidationError {
    match e.kind() {
        csv::ErrorKind::UnequalLengths {
            pos,
            expected_len,
            len,
        } => ValidationError::new(
            format!("csv row {}", pos.as_ref().map_or(0, |p| p.line())),
            format!("has {len} fields, the header has {expected_len}"),
        ),
        _ => ValidationError::new("csv", format!("cannot be read: {e}")),
    }
}

fn too_many_rows(field: &str) -> ValidationError {
    ValidationError::new(
        field,
        format!("has more than {MAX_ROWS} rows; thin the sweeps or split the file"),
    )
}

/// Position of each expected column in the header; missing ones are named together, with
/// the closest unused header as a suggestion for misspellings.
fn column_indices(header: &csv::StringRecord) -> Result<[usize; 6], ValidationError> {
    let position = |name: &str| header.iter().position(|h| h == name);
    // A column given twice: the first was read and the second silently ignored, whichever
    // held the measurement.
    for name in COLUMNS {
        let at: Vec<String> = (header.iter().enumerate())
            .filter(|(_, h)| *h == name)
            .map(|(i, _)| (i + 1).to_string())
            .collect();
        if at.len() > 1 {
            return Err(ValidationError::new(
                "columns",
                format!(
                    "name {name} {} times (columns {}); keep one",
                    at.len(),
                    at.join(", ")
                ),
            ));
        }
    }
    let missing: Vec<&str> = COLUMNS
        .iter()
        .copied()
        .filter(|c| position(c).is_none())
        .collect();
    if missing.is_empty() {
        return Ok(COLUMNS.map(|c| position(c).unwrap_or_default()));
    }
    let unused: Vec<&str> = header.iter().filter(|h| !COLUMNS.contains(h)).collect();
    let described: Vec<String> = missing
        .iter()
        .map(|&name| match closest(name, &unused) {
            Some(found) => format!("{name} (found `{found}`: did you mean {name}?)"),
            None => name.to_string(),
        })
        .collect();
    Err(ValidationError::new(
        "columns",
        format!(
            "are incomplete: missing {}; the bench CSV needs {}",
            described.join(", "),
            COLUMNS.join(", ")
        ),
    ))
}

/// The candidate within a few edits of `name` (case-insensitive), if any.
fn closest<'a>(name: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let limit = (name.len() / 3).max(2);
    candidates
        .iter()
        .map(|c| (edit_distance(&name.to_lowercase(), &c.to_lowercase()), *c))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// Levenshtein distance.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Cell-level checks: finite everywhere; ratio, speeds and clamping force positive (the bench
/// runs the primary forwards and the secondary is braked, never driven backwards).
pub(crate) fn check_rows(rows: &[BenchRow], origin: Origin) -> Result<(), ValidationError> {
    if rows.is_empty() {
        return Err(ValidationError::new(
            origin.whole(),
            "holds no measurements",
        ));
    }
    if rows.len() > MAX_ROWS {
        return Err(too_many_rows(origin.whole()));
    }
    for (i, row) in rows.iter().enumerate() {
        for (k, (v, name)) in row.values().into_iter().zip(COLUMNS).enumerate() {
            if !v.is_finite() {
                return Err(ValidationError::new(
                    origin.cell(i, name),
                    format!("must be a finite number, got {v}"),
                ));
            }
            let must_be_positive = !matches!(k, 3 | 4);
            if must_be_positive && v <= 0.0 {
                return Err(ValidationError::new(
                    origin.cell(i, name),
                    format!("must be positive, got {v}"),
                ));
            }
            let bounded = match k {
                1 => Some((OMEGA_PRI_RAD_S, "rad/s (a speed in krpm, rev/s or rpm?)")),
                5 => Some((FORCE_SEC_N, "N (a force in kN?)")),
                _ => None,
            };
            if let Some((range, unit)) = bounded
                && !range.contains(v)
            {
                return Err(ValidationError::new(
                    origin.cell(i, name),
                    format!(
                        "must be within [{}, {}] {unit}, got {v}: operating points are grouped \
                         to {} N and {} rad/s",
                        range.min, range.max, FORCE_BIN_N, OMEGA_BIN_RAD_S
                    ),
                ));
            }
        }
    }
    // A column of zeros is a channel that was not recorded (only torques can get here).
    for (k, why) in SWEPT {
        if rows.iter().all(|r| r.values()[k] == 0.0) {
            return Err(ValidationError::new(
                origin.column(COLUMNS[k]),
                format!("is zero in every row (is the channel recorded?); {why}"),
            ));
        }
    }
    Ok(())
}

/// The quantities a slip sweep varies, by position in [`COLUMNS`], and what the fit reads
/// from each.
const SWEPT: [(usize, &str); 3] = [
    (2, "the slip (Eq. 11) comes from it"),
    (
        3,
        "the Eq. 9 regression T_pri = r_T T_sec + T_loss comes from it",
    ),
    (4, "mu_eff (Eq. 12) comes from it"),
];

/// The rows of one operating point and its grouping key values.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PointRows {
    pub ratio_geometric: f64,
    /// Clamping force rounded to [`FORCE_BIN_N`].
    pub force_sec_n: f64,
    /// Primary speed rounded to [`OMEGA_BIN_RAD_S`].
    pub omega_pri_rad_s: f64,
    pub rows: Vec<BenchRow>,
}

impl PointRows {
    /// The field naming this operating point in messages.
    pub fn field(&self) -> String {
        format!(
            "operating_points[r_G={}, F_sec={}, w_pri={}]",
            self.ratio_geometric, self.force_sec_n, self.omega_pri_rad_s
        )
    }

    /// Refuses an operating point that delivers more power than it takes: the median of
    /// `T_sec w_sec / (T_pri w_pri)` over its samples with a driving primary above 1 is a
    /// channel swapped, scaled or in the wrong unit, not noise (a sample may scatter past 1
    /// at a light load; the median does not). Fitted, it gave `eta_max` 2.47 and a variator
    /// that made energy (torque_sec_nm recorded 3x too large).
    fn check_efficiency(&self) -> Result<(), ValidationError> {
        let mut eta: Vec<f64> = self
            .rows
            .iter()
            .filter(|r| r.torque_pri_nm > 0.0)
            .map(|r| r.torque_sec_nm * r.omega_sec_rad_s / (r.torque_pri_nm * r.omega_pri_rad_s))
            .collect();
        if eta.is_empty() {
            return Ok(());
        }
        eta.sort_by(f64::total_cmp);
        let median = eta[eta.len() / 2];
        if median > 1.0 {
            return Err(ValidationError::new(
                self.field(),
                format!(
                    "delivers more power than it takes: the median efficiency T_sec w_sec / \
                     (T_pri w_pri) of its {} samples is {median:.3} > 1 (a torque or speed \
                     channel swapped, scaled or in the wrong unit?)",
                    eta.len()
                ),
            ));
        }
        Ok(())
    }

    /// Refuses a sweep in which a swept quantity takes one value: the fit would be degenerate.
    fn check_swept(&self) -> Result<(), ValidationError> {
        for (k, why) in SWEPT {
            let first = self.rows[0].values()[k];
            if self.rows.iter().all(|r| r.values()[k] == first) {
                return Err(ValidationError::new(
                    format!("{}.{}", self.field(), COLUMNS[k]),
                    format!(
                        "is {first} in all {} samples, but a slip sweep must vary it: {why}",
                        self.rows.len(),
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Groups rows by (r_G, F_sec to 100 N, w_pri to 5 rad/s), ordered by those keys.
pub(crate) fn group(rows: &[BenchRow]) -> Result<Vec<PointRows>, ValidationError> {
    let mut groups: BTreeMap<(u64, i64, i64), Vec<BenchRow>> = BTreeMap::new();
    for row in rows {
        // Positive finite f64 bit patterns order like their values.
        let key = (
            row.ratio_geometric.to_bits(),
            (row.force_sec_n / FORCE_BIN_N).round() as i64,
            (row.omega_pri_rad_s / OMEGA_BIN_RAD_S).round() as i64,
        );
        groups.entry(key).or_default().push(*row);
    }
    if groups.len() > MAX_OPERATING_POINTS {
        return Err(ValidationError::new(
            "operating_points",
            format!(
                "number {}, at most {MAX_OPERATING_POINTS} are accepted",
                groups.len()
            ),
        ));
    }
    let points: Vec<PointRows> = groups
        .into_iter()
        .map(|((r, f, w), rows)| PointRows {
            ratio_geometric: f64::from_bits(r),
            force_sec_n: f as f64 * FORCE_BIN_N,
            omega_pri_rad_s: w as f64 * OMEGA_BIN_RAD_S,
            rows,
        })
        .collect();
    for p in &points {
        if p.rows.len() < MIN_POINTS {
            return Err(ValidationError::new(
                p.field(),
                format!(
                    "has {} samples, at least {MIN_POINTS} are needed for a traction curve",
                    p.rows.len()
                ),
            ));
        }
        p.check_swept()?;
        p.check_efficiency()?;
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reading_stops_at_a_raised_flag() {
        let mut csv = COLUMNS.join(",");
        for _ in 0..10 {
            csv.push_str("\n0.5,3000,150,40,100,60");
        }
        let (rows, lines) = parse_csv(&csv, &AtomicBool::new(false)).unwrap();
        assert_eq!((rows.len(), lines[9]), (10, 11));
        assert_eq!(
            parse_csv(&csv, &AtomicBool::new(true)),
            Err(FitError::Cancelled)
        );
    }

    #[test]
    fn a_column_given_twice_is_refused() {
        let csv = format!(
            "{},torque_pri_nm\n0.5,3000,150,40,100,60,1",
            COLUMNS.join(",")
        );
        let Err(FitError::Invalid(e)) = parse_csv(&csv, &AtomicBool::new(false)) else {
            panic!("accepted a duplicated column");
        };
        assert_eq!(e.field, "columns");
        assert!(e.message.contains("torque_pri_nm 2 times"), "{}", e.message);
    }

    #[test]
    fn an_operating_point_that_makes_energy_is_refused() {
        let row = |t_pri: f64, t_sec: f64, w_sec: f64| BenchRow {
            ratio_geometric: 1.0,
            omega_pri_rad_s: 150.0,
            omega_sec_rad_s: w_sec,
            torque_pri_nm: t_pri,
            torque_sec_nm: t_sec,
            force_sec_n: 10_000.0,
        };
        // A plausible sweep: efficiency about 0.95, one light-load sample past 1.
        let mut rows: Vec<BenchRow> = (0..12)
            .map(|k| {
                let t_pri = 20.0 + 5.0 * k as f64;
                row(t_pri, 0.97 * t_pri, 146.0 - k as f64)
            })
            .collect();
        rows[0] = row(2.0, 2.1, 149.0);
        assert!(group(&rows).is_ok());
        // The secondary torque recorded three times too large.
        let scaled: Vec<BenchRow> = rows
            .iter()
            .map(|r| BenchRow {
                torque_sec_nm: 3.0 * r.torque_sec_nm,
                ..*r
            })
            .collect();
        let e = group(&scaled).unwrap_err();
        assert!(e.field.starts_with("operating_points[r_G=1"), "{}", e.field);
        assert!(
            e.message.contains("more power than it takes"),
            "{}",
            e.message
        );
    }

    #[test]
    fn edit_distance_and_suggestion() {
        assert_eq!(edit_distance("torque_sec_nm", "torque_sec_nm"), 0);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(
            closest("torque_sec_nm", &["torq_sec_nm", "comment"]),
            Some("torq_sec_nm")
        );
        assert_eq!(closest("force_sec_n", &["comment"]), None);
    }
}
