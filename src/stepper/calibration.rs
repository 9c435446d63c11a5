//! Building a complete `Isolator`: the kink tables are measured above the stepper, by probes
//! of the stepper without tables ([`measure`]), and handed to its constructor
//! (`Isolator::with_kink_tables`); [`Isolator::new`] and a restored state
//! (`TryFrom<IsolatorState>`) get the shared tables of their bushing this way.

use super::isolator::{build_kernel, Input, Isolator, Kernel, Outputs};
use super::kink_tables::{KinkKind, KinkTables, StateDelta, TablesKey, KINK_TABLE_LEN, PARTS, TABLES};
use super::memory::{memory_delta, memory_fits};
use super::settings::{Memory, Settings};
use super::state::{bad_state, IsolatorState};
use crate::error::Error;
use crate::params::Params;
use crate::ramp_response::RampResponse;
use std::sync::Arc;

impl Isolator {
    /// An isolator at rest in static equilibrium with the sleeves at `x1`, `x2` at time `t0`
    /// (model.md: `y0 = (k1 x1 + k2 x2)/(k1 + k2)`, `F1 = k0 (x2 - x1) = -F2`), with the
    /// kink tables of its bushing.
    pub fn new(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64) -> Result<Isolator, Error> {
        s.validate(p)?;
        Isolator::with_kink_tables(p, s, t0, x1, x2, shared_tables(p, s))
    }
}

impl TryFrom<IsolatorState> for Isolator {
    type Error = Error;
    /// A restored state is an input like any other: everything derived from the parameters
    /// and settings is rebuilt (tables, `c_i h^{-a_i}`, substeps, the full-memory weights), the
    /// rest is cross-checked (sizes, finiteness, the grid step against max_step, the time
    /// against the grid, levels and indices in range), and an inconsistent state is refused
    /// with the name of the field.
    fn try_from(mut st: IsolatorState) -> Result<Self, Error> {
        st.settings.validate(&st.params)?;
        let substeps = st.settings.substeps(&st.params);
        let kernel: Kernel = build_kernel(&st.params, &st.settings, substeps, shared_tables(&st.params, &st.settings));
        if !st.mem.iter().zip(&kernel.el).all(|(m, k)| memory_fits(m, k)) {
            return Err(bad_state("mem", f64::NAN, "ring, head and modes of the sizes this build uses"));
        }
        st.check()?;
        Ok(Isolator::from_parts(st, Arc::new(kernel)))
    }
}

fn key(p: &Params, s: &Settings) -> TablesKey {
    let memory = matches!(s.memory, Memory::Full) as u64;
    (p.as_array().map(f64::to_bits), [s.max_step.to_bits(), s.horizon_steps.to_bits(), memory])
}

/// The kink tables of a bushing, shared by every instance with the same parameters and
/// settings (measured by the first: ~5 ms); `None` when they cannot be measured.
fn shared_tables(p: &Params, s: &Settings) -> Option<Arc<KinkTables>> {
    TABLES.get_or_build(key(p, s), || measure(p, s))
}

/// Builds the tables for a bushing, or `None` when the exact ramp response is not
/// available (the poles cannot be found) or a probe fails.
fn measure(p: &Params, s: &Settings) -> Option<KinkTables> {
    let rr = [RampResponse::new(p)?, RampResponse::power(p, 2)?, RampResponse::power(p, 3)?];
    let probe0 = Isolator::with_kink_tables(p, s, 0.0, 0.0, 0.0, None).ok()?;
    let h = probe0.grid_step();
    // the probes' jump of part p: its part of the input equals the ramp's near level 2
    let amp = |part: usize| h.powi(-(part as i32));
    // exact[part][m - 1][sleeve], all parts on one Talbot contour per time
    let mut exact: Vec<Vec<[Outputs; 2]>> = (0..PARTS).map(|_| Vec::with_capacity(KINK_TABLE_LEN)).collect();
    for m in 1..=KINK_TABLE_LEN {
        for (e, r) in exact.iter_mut().zip(RampResponse::ramps(&rr, m as f64 * h)) {
            e.push(r.map(|[f1, f2, y]| Outputs { f1, f2, y }));
        }
    }
    // the scheme's outputs at levels 1..=KINK_TABLE_LEN after a kink at level k of input j
    // with slope 1 and `c (t - t_k)^{p+1}/(p+1)!` after it, as a master sends it (value and
    // slope at every point)
    let probe = |k: usize, j: usize, part: usize, c: f64| -> Option<Vec<Outputs>> {
        let mut iso = probe0.clone();
        let tau = |n: usize| if n > k { (n - k) as f64 * h } else { 0.0 };
        let fact = |q: usize| (1..=q).product::<usize>() as f64;
        let x = |n: usize| tau(n) + c * tau(n).powi(part as i32 + 1) / fact(part + 1);
        let dx = |n: usize| if n >= k { 1.0 + c * tau(n).powi(part as i32) / fact(part) } else { 0.0 };
        let e = |i: usize| if i == j { 1.0 } else { 0.0 };
        let mut out = Vec::with_capacity(KINK_TABLE_LEN);
        for n in 0..k + KINK_TABLE_LEN {
            let inp = Input { x: [e(0) * x(n), e(1) * x(n)], dx: [e(0) * dx(n), e(1) * dx(n)], ddx: [0.0; 2] };
            iso.step_to((n + 1) as f64 * h, &inp).ok()?;
            if n + 1 > k {
                out.push(iso.outputs_with([e(0) * x(n + 1), e(1) * x(n + 1)]));
            }
        }
        Some(out)
    };
    let mut tab: [[Vec<[Outputs; 2]>; 3]; PARTS] = Default::default();
    let mut delta: [[[StateDelta; 2]; 3]; PARTS] = Default::default();
    for (kind, k) in [(KinkKind::Start, 0usize), (KinkKind::Level1, 1), (KinkKind::Later, 2)] {
        let mut rows: Vec<Vec<[Outputs; 2]>> = exact.clone();
        for j in 0..2 {
            let ramp = probe(k, j, 0, 0.0)?;
            for (part, rows) in rows.iter_mut().enumerate() {
                // part 0: E = exact - scheme(t); part p: E_p = exact(t^p/p!) -
                // (scheme(t + c t^p/p!) - scheme(t)) / c
                let with = if part == 0 { None } else { Some(probe(k, j, part, amp(part))?) };
                for m in 0..KINK_TABLE_LEN {
                    let r = &ramp[m];
                    let d = match &with {
                        None => *r,
                        Some(b) => {
                            let c = amp(part);
                            Outputs { f1: (b[m].f1 - r.f1) / c, f2: (b[m].f2 - r.f2) / c, y: (b[m].y - r.y) / c }
                        }
                    };
                    let e = &mut rows[m][j];
                    e.f1 -= d.f1;
                    e.f2 -= d.f2;
                    e.y -= d.y;
                }
                // the exact minus the scheme's v = y - x - u0 at the probe's levels 1..
                let dv: Vec<f64> = (0..k).map(|_| 0.0).chain(rows.iter().map(|r| r[j].y)).collect();
                delta[part][kind as usize][j] = StateDelta { probe_level: k as u64, mem: memory_delta(&probe0.kernel.el, s.memory, &dv) };
            }
        }
        for (part, r) in rows.into_iter().enumerate() {
            if r.iter().flatten().any(|o| !(o.f1.is_finite() && o.f2.is_finite() && o.y.is_finite())) {
                return None;
            }
            tab[part][kind as usize] = r;
        }
    }
    Some(KinkTables { h, tab, delta })
}