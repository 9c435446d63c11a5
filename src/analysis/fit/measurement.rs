//! The measured spectrum: its columns, the CSV format, synthetic spectra and decimation.

use super::super::AnalysisError;
use crate::elementary::{arg, from_polar, norm};
use crate::params::Params;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// Which transfer function a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Which {
    K11,
    K12,
    K22,
}

impl Which {
    /// Column-name prefix.
    pub fn name(self) -> &'static str {
        match self {
            Which::K11 => "k11",
            Which::K12 => "k12",
            Which::K22 => "k22",
        }
    }
    pub(super) const ALL: [Which; 3] = [Which::K11, Which::K12, Which::K22];
}

/// A measured spectrum: frequencies [Hz] (ascending) and one or more complex stiffness
/// columns [N/m].
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub f_hz: Vec<f64>,
    pub columns: Vec<(Which, Vec<Complex64>)>,
}

impl Measurement {
    /// From magnitude / phase columns; validates and sorts by frequency.
    pub fn new(f_hz: Vec<f64>, columns: Vec<(Which, Vec<Complex64>)>) -> Result<Measurement, AnalysisError> {
        let n = f_hz.len();
        if columns.is_empty() {
            return Err(AnalysisError::Data { line: 0, message: "no stiffness column (need k12_mag,k12_phase_deg and/or k11_*/k22_*)".into() });
        }
        for (w, c) in &columns {
            if c.len() != n {
                return Err(AnalysisError::Data { line: 0, message: format!("column {} has {} values for {} frequencies", w.name(), c.len(), n) });
            }
            if let Some(j) = c.iter().position(|v| !(v.re.is_finite() && v.im.is_finite()) || norm(*v) == 0.0) {
                return Err(AnalysisError::Data { line: 0, message: format!("{} at row {}: stiffness must be finite and nonzero", w.name(), j + 1) });
            }
        }
        if let Some(j) = f_hz.iter().position(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(AnalysisError::Data { line: 0, message: format!("frequency {} at row {}: need finite f > 0 Hz", f_hz[j], j + 1) });
        }
        let npar = 7;
        if 2 * n * columns.len() < 2 * npar {
            return Err(AnalysisError::Data { line: 0, message: format!("{} frequencies x {} columns: too few data for 7 parameters (need at least 7 complex values)", n, columns.len()) });
        }
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&a, &b| f_hz[a].total_cmp(&f_hz[b]));
        if idx.windows(2).any(|w| f_hz[w[0]] == f_hz[w[1]]) {
            return Err(AnalysisError::Data { line: 0, message: "repeated frequency".into() });
        }
        let f: Vec<f64> = idx.iter().map(|&i| f_hz[i]).collect();
        let columns = columns.into_iter().map(|(w, c)| (w, idx.iter().map(|&i| c[i]).collect())).collect();
        Ok(Measurement { f_hz: f, columns })
    }

    /// Synthesises the spectrum of `p` at `f_hz` for the listed transfer functions.
    pub fn synthesize(p: &Params, f_hz: &[f64], which: &[Which]) -> Result<Measurement, AnalysisError> {
        p.validate()?;
        let cols = which
            .iter()
            .map(|&w| (w, f_hz.iter().map(|&f| pick(&p.stiffness_hz(f), w)).collect()))
            .collect();
        Measurement::new(f_hz.to_vec(), cols)
    }

    pub fn column(&self, w: Which) -> Option<&[Complex64]> {
        self.columns.iter().find(|(c, _)| *c == w).map(|(_, v)| v.as_slice())
    }

    /// CSV in the format of [`parse_csv`].
    pub fn to_csv(&self) -> String {
        let mut s = String::from("f_hz");
        for (w, _) in &self.columns {
            s += &format!(",{0}_mag,{0}_phase_deg", w.name());
        }
        s.push('\n');
        for j in 0..self.f_hz.len() {
            s += &format!("{:.17e}", self.f_hz[j]);
            for (_, c) in &self.columns {
                s += &format!(",{:.17e},{:.17e}", norm(c[j]), arg(c[j]).to_degrees());
            }
            s.push('\n');
        }
        s
    }
}

fn pick(k: &crate::stiffness::Stiffness, w: Which) -> Complex64 {
    match w {
        Which::K11 => k.k11,
        Which::K12 => k.k12,
        Which::K22 => k.k22,
    }
}

/// Parses the CSV format of the module doc. Errors name the line and the problem.
pub fn parse_csv(text: &str) -> Result<Measurement, AnalysisError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hline, header) = lines.next().ok_or(AnalysisError::Data { line: 0, message: "empty file: expected a header line such as f_hz,k12_mag,k12_phase_deg,k11_mag,k11_phase_deg".into() })?;
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_ascii_lowercase()).collect();
    let pos = |n: &str| names.iter().position(|c| c == n);
    let fcol = pos("f_hz").ok_or(AnalysisError::Data { line: hline + 1, message: format!("header {header:?} has no f_hz column") })?;
    let allowed = ["f_hz", "k11_mag", "k11_phase_deg", "k12_mag", "k12_phase_deg", "k22_mag", "k22_phase_deg"];
    if let Some(bad) = names.iter().find(|n| !allowed.contains(&n.as_str())) {
        return Err(AnalysisError::Data { line: hline + 1, message: format!("unknown column {bad:?}; allowed: {}", allowed.join(", ")) });
    }
    for n in allowed {
        if names.iter().filter(|c| *c == n).count() > 1 {
            return Err(AnalysisError::Data { line: hline + 1, message: format!("column {n} appears twice") });
        }
    }
    let mut cols = Vec::new();
    for w in Which::ALL {
        let (m, p) = (pos(&format!("{}_mag", w.name())), pos(&format!("{}_phase_deg", w.name())));
        match (m, p) {
            (Some(m), Some(p)) => cols.push((w, m, p)),
            (None, None) => {}
            _ => return Err(AnalysisError::Data { line: hline + 1, message: format!("{0}_mag and {0}_phase_deg must both be present", w.name()) }),
        }
    }
    let mut f = Vec::new();
    let mut data: Vec<Vec<Complex64>> = vec![Vec::new(); cols.len()];
    for (ln, l) in lines {
        let cells: Vec<&str> = l.split(',').map(|s| s.trim()).collect();
        if cells.len() != names.len() {
            return Err(AnalysisError::Data { line: ln + 1, message: format!("{} fields, header has {}", cells.len(), names.len()) });
        }
        let num = |i: usize| -> Result<f64, AnalysisError> {
            let v: f64 = cells[i].parse().map_err(|_| AnalysisError::Data { line: ln + 1, message: format!("{}: {:?} is not a number", names[i], cells[i]) })?;
            if !v.is_finite() {
                return Err(AnalysisError::Data { line: ln + 1, message: format!("{}: {v} is not finite", names[i]) });
            }
            Ok(v)
        };
        let fv = num(fcol)?;
        if fv <= 0.0 {
            return Err(AnalysisError::Data { line: ln + 1, message: format!("f_hz = {fv}: need f > 0") });
        }
        f.push(fv);
        for (k, &(w, mi, pi)) in cols.iter().enumerate() {
            let mag = num(mi)?;
            if mag <= 0.0 {
                return Err(AnalysisError::Data { line: ln + 1, message: format!("{}_mag = {mag}: need a magnitude > 0 N/m", w.name()) });
            }
            data[k].push(from_polar(mag, num(pi)?.to_radians()));
        }
    }
    Measurement::new(f, cols.iter().map(|c| c.0).zip(data).collect())
}

/// Every `k`-th line so that at most `max_lines` remain (always keeps the first and last).
pub(super) fn decimate(data: &Measurement, max_lines: usize) -> Measurement {
    let n = data.f_hz.len();
    if n <= max_lines {
        return data.clone();
    }
    let idx: Vec<usize> = (0..max_lines).map(|i| ((i as f64) * (n - 1) as f64 / (max_lines - 1) as f64).round() as usize).collect();
    Measurement { f_hz: idx.iter().map(|&i| data.f_hz[i]).collect(), columns: data.columns.iter().map(|(w, c)| (*w, idx.iter().map(|&i| c[i]).collect())).collect() }
}
