//! Replay of recorded or foreign data through the estimator: CSV parsing (header in any order,
//! extra columns ignored, malformed rows reported with their line number and field), the batch
//! run, and the JSON-lines output of the `replay` binary. This is tool code (it allocates); the
//! estimator it drives does not.

use core::fmt;

use crate::estimator::{Estimate, Estimator, Sample, Update};
use crate::params::{ParamError, Params};

/// The columns a replay CSV must have (in any order).
pub const REQUIRED_COLUMNS: [&str; 9] = [
    "t_s", "px_m", "py_m", "pz_m", "fz_n", "qw", "qx", "qy", "qz",
];

/// A CSV problem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CsvError {
    /// The input has no header line.
    Empty,
    /// A required column is not in the header.
    MissingColumn(String),
    /// A row lacks a field (too few comma-separated values).
    MissingField {
        /// 1-based line number in the file.
        line: usize,
        /// The column name.
        field: String,
    },
    /// A field is not a number.
    Malformed {
        /// 1-based line number in the file.
        line: usize,
        /// The column name.
        field: String,
        /// The text found.
        value: String,
    },
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CsvError::Empty => write!(f, "empty input: no header line"),
            CsvError::MissingColumn(c) => write!(f, "header has no column '{c}'"),
            CsvError::MissingField { line, field } => {
                write!(f, "line {line}: field '{field}' is missing")
            }
            CsvError::Malformed { line, field, value } => {
                write!(
                    f,
                    "line {line}: field '{field}': cannot parse '{value}' as a number"
                )
            }
        }
    }
}

impl std::error::Error for CsvError {}

/// Reads the named numeric columns of a CSV text: one `[f64; N]` per row, in the order of
/// `names`. Blank lines are skipped; "nan" and "inf" parse (the estimator rejects them).
pub fn read_columns<const N: usize>(
    text: &str,
    names: &[&str; N],
) -> Result<Vec<[f64; N]>, CsvError> {
    // A UTF-8 byte-order mark (spreadsheet exports) is not part of the first column's name.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate();
    let header = loop {
        match lines.next() {
            None => return Err(CsvError::Empty),
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l,
        }
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut idx = Vec::with_capacity(names.len());
    for n in names {
        match cols.iter().position(|c| c == n) {
            Some(i) => idx.push(i),
            None => return Err(CsvError::MissingColumn((*n).to_string())),
        }
    }
    let mut rows = Vec::new();
    for (i, l) in lines {
        if l.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        let mut row = [0.0; N];
        for ((v, n), &ci) in row.iter_mut().zip(names).zip(&idx) {
            let Some(txt) = fields.get(ci) else {
                return Err(CsvError::MissingField {
                    line: i + 1,
                    field: (*n).to_string(),
                });
            };
            match txt.parse::<f64>() {
                Ok(x) => *v = x,
                Err(_) => {
                    return Err(CsvError::Malformed {
                        line: i + 1,
                        field: (*n).to_string(),
                        value: (*txt).to_string(),
                    });
                }
            }
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Parses a replay CSV into samples.
pub fn parse_csv(text: &str) -> Result<Vec<Sample>, CsvError> {
    Ok(read_columns(text, &REQUIRED_COLUMNS)?
        .into_iter()
        .map(|[t_s, px, py, pz, fz_n, qw, qx, qy, qz]| Sample {
            t_s,
            p_base: [px, py, pz],
            fz_n,
            q_cutter_to_base: [qw, qx, qy, qz],
        })
        .collect())
}

/// The last line of a replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Number of estimates.
    pub estimates: u64,
    /// Mean alpha_e over all estimates (deg), `None` without estimates.
    pub mean_alpha_e_deg: Option<f64>,
    /// Sample standard deviation of alpha_e (deg), `None` with fewer than two estimates.
    pub std_alpha_e_deg: Option<f64>,
    /// Samples rejected as invalid.
    pub rejected_samples: u64,
}

/// Runs `samples` through a fresh estimator, calling `on_estimate` for every estimate.
pub fn run(
    samples: &[Sample],
    params: Params,
    mut on_estimate: impl FnMut(&Estimate),
) -> Result<Summary, ParamError> {
    let mut est = Box::new(Estimator::new(params)?);
    let (mut n, mut sum, mut sum2) = (0u64, 0.0f64, 0.0f64);
    let mut alphas = Vec::new();
    for s in samples {
        if let Update::Estimate(e) = est.push(*s) {
            on_estimate(&e);
            let a = e.alpha_e_deg();
            n += 1;
            sum += a;
            alphas.push(a);
        }
    }
    let mean = (n > 0).then(|| sum / n as f64);
    if let Some(m) = mean {
        sum2 = alphas.iter().map(|a| (a - m) * (a - m)).sum();
    }
    Ok(Summary {
        estimates: n,
        mean_alpha_e_deg: mean,
        std_alpha_e_deg: (n > 1).then(|| (sum2 / (n - 1) as f64).sqrt()),
        rejected_samples: est.counters().rejected.total(),
    })
}

/// A JSON number (or `null` for `None` or a non-finite value).
fn num(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => serde_json::Value::from(x).to_string(),
        _ => "null".to_string(),
    }
}

/// One estimate as the replay's JSON line, keys in the documented order.
pub fn estimate_json(e: &Estimate) -> String {
    format!(
        "{{\"t_s\":{},\"alpha_e_deg\":{},\"stiffness_n_per_m\":{},\"correlation\":{},\"vel_corr_deg_s\":{}}}",
        num(Some(e.t_s)),
        num(Some(e.alpha_e_deg())),
        num(e.stiffness_n_per_m()),
        num(e.correlation),
        num(Some(e.corr_y_deg_s)),
    )
}

/// One estimate with the extensions appended after the documented keys: alpha's sigma, beta
/// and its sigma (null unless observable), the observability, the normal in the base frame, the
/// correction about x_c, and the window length.
pub fn estimate_json_extended(e: &Estimate) -> String {
    let base = estimate_json(e);
    let base = base.strip_suffix('}').unwrap_or(&base);
    let obs = match e.observability {
        crate::Observability::AboutYc => "about_yc",
        crate::Observability::Full => "full",
    };
    let n = e.normal_base;
    format!(
        "{base},\"alpha_sigma_deg\":{},\"beta_deg\":{},\"beta_sigma_deg\":{},\"observability\":\"{obs}\",\"normal_base\":[{},{},{}],\"vel_corr_x_deg_s\":{},\"window_len\":{}}}",
        num(Some(e.alpha_sigma_rad.to_degrees())),
        num(e.beta_rad.map(f64::to_degrees)),
        num(e.beta_sigma_rad.map(f64::to_degrees)),
        num(Some(n[0])),
        num(Some(n[1])),
        num(Some(n[2])),
        num(Some(e.corr_x_deg_s)),
        e.window_len,
    )
}

/// The summary as the replay's last JSON line, keys in the documented order.
pub fn summary_json(s: &Summary) -> String {
    format!(
        "{{\"summary\":{{\"estimates\":{},\"mean_alpha_e_deg\":{},\"std_alpha_e_deg\":{},\"rejected_samples\":{}}}}}",
        s.estimates,
        num(s.mean_alpha_e_deg),
        num(s.std_alpha_e_deg),
        s.rejected_samples,
    )
}

#[cfg(test)]
// Tests may index and cast freely: a panic there is a failed test.
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
mod tests {
    use super::*;

    #[test]
    fn header_any_order_and_extra_columns() {
        let text = "qz,extra,t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy\n0,hello,1.5,1,2,3,4.5,1,0,0\n\n";
        let s = parse_csv(text).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].t_s, 1.5);
        assert_eq!(s[0].p_base, [1.0, 2.0, 3.0]);
        assert_eq!(s[0].fz_n, 4.5);
        assert_eq!(s[0].q_cutter_to_base, [1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn bom_and_crlf_are_accepted() {
        let text = "\u{feff}t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz\r\n1,2,3,4,5,1,0,0,0\r\n";
        let s = parse_csv(text).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].t_s, 1.0);
        assert_eq!(s[0].q_cutter_to_base, [1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn malformed_rows_name_line_and_field() {
        let h = "t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz\n";
        let text = format!("{h}0,0,0,0,1,1,0,0,0\n0.01,0,abc,0,1,1,0,0,0\n");
        let e = parse_csv(&text).unwrap_err();
        assert_eq!(
            e,
            CsvError::Malformed {
                line: 3,
                field: "py_m".into(),
                value: "abc".into()
            }
        );
        assert!(e.to_string().contains("line 3"));
        assert!(e.to_string().contains("py_m"));
        let text = format!("{h}0,0,0,0,1,1,0\n");
        assert_eq!(
            parse_csv(&text).unwrap_err(),
            CsvError::MissingField {
                line: 2,
                field: "qy".into()
            }
        );
        assert_eq!(
            parse_csv("t_s,px_m\n").unwrap_err(),
            CsvError::MissingColumn("py_m".into())
        );
        assert_eq!(parse_csv("").unwrap_err(), CsvError::Empty);
    }

    #[test]
    fn nan_parses_and_is_counted_as_rejected() {
        let h = "t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz\n";
        let text = format!("{h}0,nan,0,0,1,1,0,0,0\n0.01,0,0,0,inf,1,0,0,0\n");
        let s = parse_csv(&text).unwrap();
        let sum = run(&s, Params::default(), |_| {}).unwrap();
        assert_eq!(sum.rejected_samples, 2);
        assert_eq!(sum.estimates, 0);
        assert_eq!(sum.mean_alpha_e_deg, None);
        let j = summary_json(&sum);
        assert_eq!(
            j,
            r#"{"summary":{"estimates":0,"mean_alpha_e_deg":null,"std_alpha_e_deg":null,"rejected_samples":2}}"#
        );
    }
}
