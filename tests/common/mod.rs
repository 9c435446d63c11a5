//! Shared by the integration tests: one seeded random-number generator and the FMI 2.0
//! co-simulation state table, written out here independently of the code under test.
#![allow(dead_code)]

use fractional_isolator::fmi::state::State;

// ---------------------------------------------------------------------------------------
// random numbers

/// splitmix64 (Steele, Lea, Flood 2014; the generator behind `java.util.SplittableRandom`):
/// deterministic, seedable with any u64, good enough for test inputs and noise.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in 0..n.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in (0, 1) (never 0: safe under ln).
    pub fn open_unit(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    pub fn pick<T: Copy>(&mut self, v: &[T]) -> T {
        v[self.below(v.len())]
    }
    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    /// Standard normal (Box–Muller).
    pub fn gauss(&mut self) -> f64 {
        let (a, b) = (self.open_unit(), self.open_unit());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

// ---------------------------------------------------------------------------------------
// the FMI 2.0 co-simulation state table

/// Columns of [`FMI2_CS_TABLE`], in the order of the standard's table (FMI 2.0.x,
/// section 4.2.4, "State Machine of Calling Sequence from Master to Slave").
pub const COLUMNS: [State; 10] = [
    State::StartAndEnd,
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepInProgress,
    State::StepFailed,
    State::StepCanceled,
    State::Terminated,
    State::Error,
    State::Fatal,
];

/// Which function may be called in which state: `x` = allowed, `-` = not allowed.
///
/// Copied by hand, not generated: the columns StartAndEnd .. Terminated are the Reference
/// FMUs' masks (modelica/Reference-FMUs, src/fmi2Functions.c, `MASK_fmi2*`, with the
/// model-exchange states dropped); those FMUs have no Error state (an error terminates
/// them), so the Error and Fatal columns are the standard's: after fmi2Error only Get*,
/// the FMU-state functions, Reset, FreeInstance and SetDebugLogging (and the two
/// instance-free queries) are allowed (footnote 7 of the standard for the Get*: the values
/// are for debugging); after fmi2Fatal nothing but the two queries.
pub const FMI2_CS_TABLE: [(&str, &str); 34] = [
    //                              start inst init cmpl prog fail canc term err  fatal
    ("fmi2GetTypesPlatform",         "x    x    x    x    x    x    x    x    x    x"),
    ("fmi2GetVersion",               "x    x    x    x    x    x    x    x    x    x"),
    ("fmi2SetDebugLogging",          "-    x    x    x    x    x    x    x    x    -"),
    ("fmi2Instantiate",              "x    -    -    -    -    -    -    -    -    -"),
    ("fmi2FreeInstance",             "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2SetupExperiment",          "-    x    -    -    -    -    -    -    -    -"),
    ("fmi2EnterInitializationMode",  "-    x    -    -    -    -    -    -    -    -"),
    ("fmi2ExitInitializationMode",   "-    -    x    -    -    -    -    -    -    -"),
    ("fmi2Terminate",                "-    -    -    x    -    x    -    -    -    -"),
    ("fmi2Reset",                    "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2GetReal",                  "-    -    x    x    -    x    x    x    x    -"),
    ("fmi2GetInteger",               "-    -    x    x    -    x    x    x    x    -"),
    ("fmi2GetBoolean",               "-    -    x    x    -    x    x    x    x    -"),
    ("fmi2GetString",                "-    -    x    x    -    x    x    x    x    -"),
    ("fmi2SetReal",                  "-    x    x    x    -    -    -    -    -    -"),
    ("fmi2SetInteger",               "-    x    x    x    -    -    -    -    -    -"),
    ("fmi2SetBoolean",               "-    x    x    x    -    -    -    -    -    -"),
    ("fmi2SetString",                "-    x    x    x    -    -    -    -    -    -"),
    ("fmi2GetFMUstate",              "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2SetFMUstate",              "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2FreeFMUstate",             "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2SerializedFMUstateSize",   "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2SerializeFMUstate",        "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2DeSerializeFMUstate",      "-    x    x    x    -    x    x    x    x    -"),
    ("fmi2GetDirectionalDerivative", "-    -    x    x    -    x    x    x    x    -"),
    ("fmi2SetRealInputDerivatives",  "-    x    x    x    -    -    -    -    -    -"),
    ("fmi2GetRealOutputDerivatives", "-    -    -    x    -    x    x    x    x    -"),
    ("fmi2DoStep",                   "-    -    -    x    -    -    -    -    -    -"),
    ("fmi2CancelStep",               "-    -    -    -    x    -    -    -    -    -"),
    ("fmi2GetStatus",                "-    -    -    x    x    x    -    x    -    -"),
    ("fmi2GetRealStatus",            "-    -    -    x    x    x    -    x    -    -"),
    ("fmi2GetIntegerStatus",         "-    -    -    x    x    x    -    x    -    -"),
    ("fmi2GetBooleanStatus",         "-    -    -    x    x    x    -    x    -    -"),
    ("fmi2GetStringStatus",          "-    -    -    x    x    x    -    x    -    -"),
];

/// Whether the standard allows calling the function named `name` (e.g. "fmi2DoStep") in
/// `state`. Panics on a name the table does not have.
pub fn fmi2_allowed(name: &str, state: State) -> bool {
    let (_, row) = FMI2_CS_TABLE.iter().find(|(n, _)| *n == name).unwrap_or_else(|| panic!("{name} is not an FMI 2.0 co-simulation function"));
    debug_assert_eq!(row.split_whitespace().count(), COLUMNS.len(), "row {name}");
    let col = COLUMNS.iter().position(|&s| s == state).expect("state");
    match row.split_whitespace().nth(col).unwrap_or_else(|| panic!("row {name} is short")) {
        "x" => true,
        "-" => false,
        c => panic!("cell {c:?} of {name}"),
    }
}
