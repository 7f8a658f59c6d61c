//! The batch table: held in columns (the server, `--format json`), written as JSON columnar
//! or CSV row by row, and the merge of shard tables back into the whole one.
//!
//! JSON: `{"runs_total", "batch_sha256", "shard": {"index", "count"} | null, "combine", "varied": [paths],
//! "outputs": [figures], "rows", "columns": {"run": [...], "<path>": [...], "<figure>":
//! [...], "error": [null | {"code", "field"?, "message"}]}}` (columns by name, sorted).
//! CSV: `run,<paths...>,<figures...>,error_code,error_field,error_message`; a varied value
//! that is not a number or a string is written as its JSON text.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;

use serde::ser::{SerializeMap, SerializeSeq, SerializeStruct};
use serde::{Deserialize, Serialize, Serializer};
use serde_json::Value;

use super::{BatchPlan, Combine, Row, RowError, Shard};

/// A finished (or growing) table in memory: each path's values once, each row's index into
/// them, the figures as numbers.
#[derive(Debug, Clone)]
pub struct Table {
    pub runs_total: usize,
    /// [`BatchPlan::fingerprint`].
    pub batch_sha256: String,
    pub shard: Option<Shard>,
    pub combine: Combine,
    pub varied: Vec<String>,
    pub outputs: Vec<String>,
    axes: Vec<Vec<Value>>,
    run: Vec<usize>,
    value_index: Vec<Vec<u32>>,
    figures: Vec<Vec<Option<f64>>>,
    errors: Vec<Option<RowError>>,
}

impl Table {
    pub fn new(plan: &BatchPlan, shard: Option<Shard>) -> Table {
        let axes: Vec<Vec<Value>> = plan.values.clone();
        Table {
            runs_total: plan.runs,
            batch_sha256: plan.fingerprint(),
            shard,
            combine: plan.combine,
            varied: plan.paths().map(String::from).collect(),
            outputs: plan.outputs.clone(),
            value_index: vec![Vec::new(); axes.len()],
            axes,
            run: Vec::new(),
            figures: vec![Vec::new(); plan.outputs.len()],
            errors: Vec::new(),
        }
    }

    pub fn push(&mut self, plan: &BatchPlan, row: Row) {
        self.run.push(row.run);
        for (col, i) in self.value_index.iter_mut().zip(plan.value_indices(row.run)) {
            col.push(i as u32);
        }
        match row.figures {
            Ok(f) => {
                self.figures.iter_mut().zip(f).for_each(|(c, v)| c.push(v));
                self.errors.push(None);
            }
            Err(e) => {
                self.figures.iter_mut().for_each(|c| c.push(None));
                self.errors.push(Some(e));
            }
        }
    }

    pub fn len(&self) -> usize {
        self.run.len()
    }

    pub fn is_empty(&self) -> bool {
        self.run.is_empty()
    }

    /// Rows with an error.
    pub fn failed(&self) -> usize {
        self.errors.iter().filter(|e| e.is_some()).count()
    }

    pub fn write_csv(&self, w: impl Write) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(csv_header(&self.varied, &self.outputs))?;
        for k in 0..self.len() {
            let values: Vec<&Value> = self
                .axes
                .iter()
                .zip(&self.value_index)
                .map(|(a, i)| &a[i[k] as usize])
                .collect();
            let figures: Vec<Option<f64>> = self.figures.iter().map(|c| c[k]).collect();
            write_csv_row(
                &mut out,
                self.run[k],
                &values,
                &figures,
                self.errors[k].as_ref(),
            )?;
        }
        out.flush()?;
        Ok(())
    }
}

/// The CSV header of a table.
pub fn csv_header(varied: &[String], outputs: &[String]) -> Vec<String> {
    let fixed = ["error_code", "error_field", "error_message"].map(String::from);
    std::iter::once("run".to_string())
        .chain(varied.iter().cloned())
        .chain(outputs.iter().cloned())
        .chain(fixed)
        .collect()
}

fn value_cell(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A figure as JSON: whole numbers (counts, zeros) without a fraction, others as the
/// shortest text that reads back to the same `f64`.
fn figure_number(f: f64) -> Option<serde_json::Number> {
    const EXACT: f64 = 9_007_199_254_740_992.0;
    if f.fract() == 0.0 && f.abs() < EXACT {
        Some((f as i64).into())
    } else {
        serde_json::Number::from_f64(f)
    }
}

fn figure_cell(f: Option<f64>) -> String {
    f.and_then(figure_number)
        .map_or_else(String::new, |n| n.to_string())
}

/// One CSV row.
pub fn write_csv_row<W: Write>(
    out: &mut csv::Writer<W>,
    run: usize,
    values: &[&Value],
    figures: &[Option<f64>],
    error: Option<&RowError>,
) -> csv::Result<()> {
    let mut rec: Vec<String> = Vec::with_capacity(4 + values.len() + figures.len());
    rec.push(run.to_string());
    rec.extend(values.iter().map(|v| value_cell(v)));
    rec.extend(figures.iter().map(|&f| figure_cell(f)));
    match error {
        Some(e) => {
            rec.push(e.code.clone());
            rec.push(e.field.clone().unwrap_or_default());
            rec.push(e.message.clone());
        }
        None => rec.extend([String::new(), String::new(), String::new()]),
    }
    out.write_record(&rec)
}

/// Any table document read back (a shard's JSON output): the same shape, columns generic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TableDoc {
    /// Runs of the whole batch (a shard holds some of them).
    pub runs_total: usize,
    /// What identifies the batch (SHA-256, hex, of its base request as it runs, its paths
    /// with their values, `combine` and the outputs): every shard of one batch has the
    /// same, and `gncvt batch merge` refuses shards that differ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_sha256: Option<String>,
    /// Which shard this table is; `null` for the whole batch.
    pub shard: Option<Shard>,
    pub combine: Combine,
    /// The varied request paths, in `vary` order (each is a column).
    pub varied: Vec<String>,
    /// The summary figures, in `outputs` order (each is a column).
    pub outputs: Vec<String>,
    /// Rows in this table.
    pub rows: usize,
    /// Columns by name: `run` (run index), each varied path, each figure (`null` where the
    /// run has no such figure or failed) and `error` (`null` or `{code, field?, message}`).
    #[schema(value_type = Object)]
    pub columns: BTreeMap<String, Vec<Value>>,
}

impl Serialize for Table {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("TableDoc", 8)?;
        st.serialize_field("runs_total", &self.runs_total)?;
        st.serialize_field("batch_sha256", &self.batch_sha256)?;
        st.serialize_field("shard", &self.shard)?;
        st.serialize_field("combine", &self.combine)?;
        st.serialize_field("varied", &self.varied)?;
        st.serialize_field("outputs", &self.outputs)?;
        st.serialize_field("rows", &self.len())?;
        st.serialize_field("columns", &Columns(self))?;
        st.end()
    }
}

struct Columns<'a>(&'a Table);

enum Column<'a> {
    Run(&'a [usize]),
    Values(&'a [Value], &'a [u32]),
    Figures(&'a [Option<f64>]),
    Errors(&'a [Option<RowError>]),
}

impl Serialize for Columns<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let t = self.0;
        let mut cols: BTreeMap<&str, Column> = BTreeMap::new();
        cols.insert("run", Column::Run(&t.run));
        cols.insert("error", Column::Errors(&t.errors));
        for (k, name) in t.varied.iter().enumerate() {
            cols.insert(name, Column::Values(&t.axes[k], &t.value_index[k]));
        }
        for (k, name) in t.outputs.iter().enumerate() {
            cols.insert(name, Column::Figures(&t.figures[k]));
        }
        let mut m = s.serialize_map(Some(cols.len()))?;
        for (name, col) in cols {
            m.serialize_entry(name, &col)?;
        }
        m.end()
    }
}

impl Serialize for Column<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Column::Run(r) => r.serialize(s),
            Column::Figures(f) => {
                let mut seq = s.serialize_seq(Some(f.len()))?;
                for v in *f {
                    seq.serialize_element(&v.and_then(figure_number))?;
                }
                seq.end()
            }
            Column::Errors(e) => e.serialize(s),
            Column::Values(axis, index) => {
                let mut seq = s.serialize_seq(Some(index.len()))?;
                for &i in *index {
                    seq.serialize_element(&axis[i as usize])?;
                }
                seq.end()
            }
        }
    }
}

impl TableDoc {
    fn write_csv(&self, w: impl Write) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(csv_header(&self.varied, &self.outputs))?;
        let col = |name: &str| self.columns.get(name).map(Vec::as_slice).unwrap_or(&[]);
        let (runs, errors) = (col("run"), col("error"));
        for k in 0..self.rows {
            let values: Vec<&Value> = self.varied.iter().map(|p| &col(p)[k]).collect();
            let figures: Vec<Option<f64>> =
                self.outputs.iter().map(|o| col(o)[k].as_f64()).collect();
            let error: Option<RowError> = serde_json::from_value(errors[k].clone()).ok();
            let run = runs[k].as_u64().unwrap_or(0) as usize;
            write_csv_row(&mut out, run, &values, &figures, error.as_ref())?;
        }
        out.flush()?;
        Ok(())
    }

    /// Checks the columns are all there and as long as `rows`.
    fn check(&self, file: &str) -> Result<(), MergeError> {
        let names = ["run", "error"]
            .into_iter()
            .chain(self.varied.iter().map(String::as_str))
            .chain(self.outputs.iter().map(String::as_str));
        for name in names {
            match self.columns.get(name) {
                Some(c) if c.len() == self.rows => {}
                _ => {
                    return Err(MergeError::Invalid {
                        file: file.into(),
                        message: format!("column `{name}` is missing or not {} long", self.rows),
                    });
                }
            }
        }
        if self.columns["run"].iter().any(|r| r.as_u64().is_none()) {
            return Err(MergeError::Invalid {
                file: file.into(),
                message: "`run` holds a value that is not a run index".into(),
            });
        }
        Ok(())
    }
}

/// Why shard tables do not merge.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
    #[error("{file} is not from the same batch as {first}: its {what} differ")]
    Mismatch {
        file: String,
        first: String,
        what: &'static str,
    },
    #[error("run {run} is in more than one input")]
    Duplicate { run: usize },
    #[error("run {run} is in no input (a shard is missing)")]
    Missing { run: usize },
    #[error("the inputs mix JSON and CSV tables; merge one kind")]
    Mixed,
    #[error("CSV tables merge to CSV only (run the shards with --format json for a JSON table)")]
    CsvToJson,
    #[error("no input tables")]
    Empty,
    #[error(transparent)]
    Csv(#[from] csv::Error),
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Merges shard tables (`(name, text)` of each, JSON or CSV) into the whole table in run
/// order, written to `w` as JSON or (`csv`) CSV. JSON inputs must hold every run of the
/// batch exactly once; CSV inputs, which do not say the batch's size, every run from 0 to
/// the largest they hold.
pub fn merge(
    inputs: &[(String, String)],
    csv_out: Option<bool>,
    mut w: impl Write,
) -> Result<(), MergeError> {
    let (first_name, first) = inputs.first().ok_or(MergeError::Empty)?;
    let is_json = |t: &str| t.trim_start().starts_with('{');
    if inputs.iter().any(|(_, t)| is_json(t) != is_json(first)) {
        return Err(MergeError::Mixed);
    }
    if !is_json(first) {
        if csv_out == Some(false) {
            return Err(MergeError::CsvToJson);
        }
        return merge_csv(inputs, w);
    }
    let mut docs = Vec::new();
    for (name, text) in inputs {
        let doc: TableDoc = serde_json::from_str(text).map_err(|e| MergeError::Invalid {
            file: name.clone(),
            message: format!("not a batch table: {e}"),
        })?;
        doc.check(name)?;
        docs.push(doc);
    }
    let head = &docs[0];
    for (doc, (name, _)) in docs.iter().zip(inputs) {
        let what = if doc.batch_sha256 != head.batch_sha256 {
            Some("batch fingerprints (batch_sha256: another request's shards)")
        } else if doc.runs_total != head.runs_total {
            Some("run counts")
        } else if doc.varied != head.varied || doc.combine != head.combine {
            Some("varied paths")
        } else if doc.outputs != head.outputs {
            Some("outputs")
        } else {
            None
        };
        if let Some(what) = what {
            return Err(MergeError::Mismatch {
                file: name.clone(),
                first: first_name.clone(),
                what,
            });
        }
    }
    // (doc, row) of every run, by run index.
    let mut at: Vec<Option<(usize, usize)>> = vec![None; head.runs_total];
    for (d, doc) in docs.iter().enumerate() {
        for (k, r) in doc.columns["run"].iter().enumerate() {
            let run = r.as_u64().unwrap_or(u64::MAX) as usize;
            match at.get_mut(run) {
                None => {
                    return Err(MergeError::Invalid {
                        file: inputs[d].0.clone(),
                        message: format!(
                            "run {run} is beyond the batch's {} runs",
                            head.runs_total
                        ),
                    });
                }
                Some(Some(_)) => return Err(MergeError::Duplicate { run }),
                Some(slot) => *slot = Some((d, k)),
            }
        }
    }
    if let Some(run) = at.iter().position(Option::is_none) {
        return Err(MergeError::Missing { run });
    }
    let names: BTreeSet<&String> = head.columns.keys().collect();
    let columns = names
        .into_iter()
        .map(|name| {
            let col = at
                .iter()
                .flatten()
                .map(|&(d, k)| docs[d].columns[name][k].clone())
                .collect();
            (name.clone(), col)
        })
        .collect();
    let whole = TableDoc {
        runs_total: head.runs_total,
        batch_sha256: head.batch_sha256.clone(),
        shard: None,
        combine: head.combine,
        varied: head.varied.clone(),
        outputs: head.outputs.clone(),
        rows: head.runs_total,
        columns,
    };
    if csv_out == Some(true) {
        whole.write_csv(&mut w)?;
    } else {
        serde_json::to_writer(&mut w, &whole).map_err(std::io::Error::from)?;
        w.write_all(b"\n")?;
    }
    Ok(())
}

fn merge_csv(inputs: &[(String, String)], w: impl Write) -> Result<(), MergeError> {
    let mut header: Option<csv::StringRecord> = None;
    let mut rows: Vec<(usize, csv::StringRecord)> = Vec::new();
    for (name, text) in inputs {
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let h = r.headers()?.clone();
        match &header {
            None => header = Some(h),
            Some(first) if *first != h => {
                return Err(MergeError::Mismatch {
                    file: name.clone(),
                    first: inputs[0].0.clone(),
                    what: "columns",
                });
            }
            Some(_) => {}
        }
        for rec in r.records() {
            let rec = rec?;
            let run =
                rec.get(0)
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| MergeError::Invalid {
                        file: name.clone(),
                        message: "a row whose first cell is not a run index".into(),
                    })?;
            rows.push((run, rec));
        }
    }
    rows.sort_by_key(|(run, _)| *run);
    for (k, (run, _)) in rows.iter().enumerate() {
        if *run < k {
            return Err(MergeError::Duplicate { run: *run });
        }
        if *run > k {
            return Err(MergeError::Missing { run: k });
        }
    }
    let mut out = csv::Writer::from_writer(w);
    if let Some(h) = header {
        out.write_record(&h)?;
    }
    for (_, rec) in rows {
        out.write_record(&rec)?;
    }
    out.flush()?;
    Ok(())
}
