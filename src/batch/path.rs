//! A request path of `vary`: dotted members with optional indices
//! (`parameters.vehicle.mass_kg`, `scenario.steps[1].t_s`), set into a request's JSON.

use serde_json::{Map, Value};

/// One step of a path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    Member(String),
    Index(usize),
}

/// A parsed path and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestPath {
    text: String,
    segments: Vec<Segment>,
}

impl RequestPath {
    /// `a.b[2].c`; members are non-empty and hold no brackets or dots.
    pub fn parse(text: &str) -> Result<RequestPath, String> {
        let bad = |why: &str| {
            format!(
                "is not a request path ({why}); write e.g. parameters.vehicle.mass_kg or scenario.steps[1].t_s"
            )
        };
        let mut segments = Vec::new();
        for part in text.split('.') {
            let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
            if name.is_empty() || name.contains(']') {
                return Err(bad("an empty or malformed member"));
            }
            segments.push(Segment::Member(name.to_string()));
            while !rest.is_empty() {
                let close = rest.find(']').ok_or_else(|| bad("an unclosed ["))?;
                let index = rest[1..close]
                    .parse()
                    .map_err(|_| bad("an index that is not a number"))?;
                segments.push(Segment::Index(index));
                rest = &rest[close + 1..];
                if !rest.is_empty() && !rest.starts_with('[') {
                    return Err(bad("text after ]"));
                }
            }
        }
        Ok(RequestPath {
            text: text.to_string(),
            segments,
        })
    }

    pub fn as_str(&self) -> &str {
        &self.text
    }

    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The value at this path in `root`, if there is one.
    pub fn get<'a>(&self, root: &'a Value) -> Option<&'a Value> {
        self.segments.iter().try_fold(root, |at, seg| match seg {
            Segment::Member(name) => at.get(name),
            Segment::Index(i) => at.get(*i),
        })
    }

    /// Whether one of the two paths lies inside the other (or they are the same).
    pub fn overlaps(&self, other: &RequestPath) -> bool {
        let n = self.segments.len().min(other.segments.len());
        self.segments[..n] == other.segments[..n]
    }

    /// Sets `value` at this path in `root`, making the missing objects on the way (the
    /// request is partial overrides); an index must exist in the base.
    pub fn set(&self, root: &mut Value, value: Value) -> Result<(), String> {
        let mut at = root;
        let mut walked = String::new();
        for (k, seg) in self.segments.iter().enumerate() {
            let last = k + 1 == self.segments.len();
            at = match seg {
                Segment::Member(name) => {
                    if at.is_null() {
                        *at = Value::Object(Map::new());
                    }
                    let Value::Object(m) = at else {
                        return Err(format!(
                            "cannot be set: `{walked}` of the base is not an object"
                        ));
                    };
                    walked = if walked.is_empty() {
                        name.clone()
                    } else {
                        format!("{walked}.{name}")
                    };
                    m.entry(name.clone()).or_insert(Value::Null)
                }
                Segment::Index(i) => {
                    let len = at.as_array().map(Vec::len);
                    match at {
                        Value::Array(a) if *i < a.len() => {
                            walked = format!("{walked}[{i}]");
                            &mut a[*i]
                        }
                        _ => {
                            return Err(format!(
                                "cannot be set: `{walked}` of the base has {} element(s), no [{i}]",
                                len.unwrap_or(0)
                            ));
                        }
                    }
                }
            };
            if last {
                *at = value;
                return Ok(());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn paths_parse_and_set() {
        let p = RequestPath::parse("scenario.steps[1].t_s").unwrap();
        assert_eq!(
            p.segments(),
            [
                Segment::Member("scenario".into()),
                Segment::Member("steps".into()),
                Segment::Index(1),
                Segment::Member("t_s".into())
            ]
        );
        let mut v = json!({"scenario": {"steps": [{"t_s": 1}, {"t_s": 2}]}});
        p.set(&mut v, json!(3)).unwrap();
        assert_eq!(v["scenario"]["steps"][1]["t_s"], json!(3));
        let mut v = json!({});
        RequestPath::parse("parameters.vehicle.mass_kg")
            .unwrap()
            .set(&mut v, json!(1))
            .unwrap();
        assert_eq!(v, json!({"parameters": {"vehicle": {"mass_kg": 1}}}));
        let mut v = json!({"scenario": "paper_fig8"});
        assert!(
            RequestPath::parse("scenario.t_end_s")
                .unwrap()
                .set(&mut v, json!(1))
                .is_err()
        );
        for bad in ["", "a..b", "a[", "a[x]", "a]b", "a[1]b", ".a"] {
            assert!(RequestPath::parse(bad).is_err(), "{bad}");
        }
    }
}
