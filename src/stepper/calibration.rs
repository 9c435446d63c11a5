//! Building a complete `Isolator`: the kink tables are measured by probes of the stepper
//! without tables and handed to its constructor (`Isolator::new`), and a restored state gets
//! the same tables (`TryFrom<IsolatorState>`).

use crate::error::Error;
use crate::params::Params;
use std::sync::Arc;
use super::settings::*;
use super::kernel::*;
use super::level::*;
use super::interval::*;
use super::state::*;
use super::isolator::*;

impl TryFrom<IsolatorState> for Isolator {
    type Error = Error;
    /// A restored state is an input like any other: everything derived from the parameters
    /// and settings is rebuilt (tables, `c_i h^{-a_i}`, substeps, the full-memory weights), the
    /// rest is cross-checked (sizes, finiteness, the grid step against max_step, the time
    /// against the grid, levels and indices in range), and an inconsistent state is refused
    /// with the name of the field.
    fn try_from(mut st: IsolatorState) -> Result<Self, Error> {
        st.settings.validate(&st.params)?;
        let kernel = Arc::new(build_kernel(&st.params, &st.settings, st.settings.substeps(&st.params), true));
        for (m, k) in st.mem.iter().zip(&kernel.el) {
            if m.ring.len() != 2 * RECENT || m.head >= RECENT || m.modes.len() != k.far_c.len() {
                return Err(bad_state("mem", f64::NAN, "ring, head and modes of the sizes this build uses"));
            }
        }
        check_state(&mut st)?;
        let mut iso = Isolator {
            st,
            kernel,
            steady: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            own: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            resp_kind: RespKind::None,
            late: LateLevel::default(),
        };
        iso.late = iso.late_level();
        if let Some(iv) = iso.st.input.interval {
            iso.response_for(&iv);
        }
        Ok(iso)
    }
}

impl Isolator {
    /// An isolator at rest in static equilibrium with the sleeves at `x1`, `x2` at time `t0`
    /// (model.md: `y0 = (k1 x1 + k2 x2)/(k1 + k2)`, `F1 = k0 (x2 - x1) = -F2`).
    pub fn new(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64) -> Result<Isolator, Error> {
        Self::build(p, s, t0, x1, x2, true)
    }

    /// [`Isolator::new`] without the kink tables (the probes that measure them).
    pub(super) fn without_kink_tables(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64) -> Result<Isolator, Error> {
        Self::build(p, s, t0, x1, x2, false)
    }
}
