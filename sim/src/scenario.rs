//! Scenario files: the TOML description of one run (plate pose and misalignment, blanket,
//! sensor, arm, operator motion, desired force, reference driver, seed).
//!
//! Every table rejects unknown fields; parse errors and validation errors name the field and the
//! line ([`ScenarioError`]). See `sim/README.md` for the format and `sim/scenarios/` for examples.

use serde::Deserialize;
use std::fmt;

/// A whole scenario.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name, seed and duration.
    pub run: RunSpec,
    /// Simulation step settings.
    #[serde(default)]
    pub sim: SimSpec,
    /// Arm servo and calibration error.
    #[serde(default)]
    pub arm: ArmSpec,
    /// Plate pose and misalignment.
    pub plate: PlateSpec,
    /// Blanket over the plate.
    #[serde(default)]
    pub blanket: BlanketSpec,
    /// Force/torque sensor.
    #[serde(default)]
    pub sensor: SensorSpec,
    /// Desired normal force profile.
    #[serde(default)]
    pub force: ForceSpec,
    /// The operator's commanded motion.
    pub operator: OperatorSpec,
    /// Reference driver (test fixture) settings.
    #[serde(default)]
    pub driver: DriverSpec,
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Scenario name.
    pub name: String,
    /// Seed of every random process.
    pub seed: u64,
    /// Simulated duration (s).
    pub duration_s: f64,
}

/// `[sim]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimSpec {
    /// Physics substeps per 1 ms flight tick.
    pub substeps: u32,
    /// Sensor sample rate (Hz): 1000, 2000, 4000 or 8000, at most 1000 * substeps.
    pub sensor_rate_hz: f64,
}

impl Default for SimSpec {
    fn default() -> Self {
        Self {
            substeps: 2,
            sensor_rate_hz: 1000.0,
        }
    }
}

/// `[arm]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSpec {
    /// Joint position gains (N m / rad).
    pub kp: [f64; 7],
    /// Joint velocity gains (N m s / rad).
    pub kd: [f64; 7],
    /// Effective joint inertias (kg m^2).
    pub inertia: [f64; 7],
    /// Viscous joint friction (N m s / rad).
    pub viscous: [f64; 7],
    /// Torque limits (N m).
    pub torque_limit: [f64; 7],
    /// Encoder counts per joint revolution.
    pub encoder_counts_per_rev: [f64; 7],
    /// Std of the calibration error of DH lengths (m); 0 = truth equals nominal.
    pub calibration_error_m: f64,
    /// Std of the calibration error of DH angles (deg).
    pub calibration_error_deg: f64,
    /// Posture the start-pose IK starts from and the driver's null space pulls towards (rad).
    pub comfort_q: [f64; 7],
    /// Cable transmission stiffness per joint (N m / rad), between the motor (where the
    /// encoder is) and the link; 0 = rigid (default). The encoders then miss the link's
    /// deflection under the contact load.
    pub transmission_stiffness: [f64; 7],
}

impl Default for ArmSpec {
    fn default() -> Self {
        let kp: [f64; 7] = [900.0, 2500.0, 600.0, 500.0, 50.0, 50.0, 8.0];
        let inertia: [f64; 7] = [1.6, 1.2, 0.35, 0.25, 0.012, 0.012, 0.0015];
        let mut kd = [0.0; 7];
        for i in 0..7 {
            // Damping ratio 0.8.
            kd[i] = 1.6 * (kp[i] * inertia[i]).sqrt();
        }
        // libbarrett motor-to-joint ratios times 4096 counts per motor revolution.
        let ratio = [42.0, 28.25, 28.25, 18.0, 9.48, 9.48, 14.93];
        let mut enc = [0.0; 7];
        for i in 0..7 {
            enc[i] = 4096.0 * ratio[i];
        }
        Self {
            kp,
            kd,
            inertia,
            viscous: [0.05, 0.05, 0.02, 0.02, 0.002, 0.002, 0.0005],
            torque_limit: [25.0, 20.0, 15.0, 15.0, 5.0, 5.0, 5.0],
            encoder_counts_per_rev: enc,
            calibration_error_m: 0.0003,
            calibration_error_deg: 0.02,
            comfort_q: [0.0, 0.6, 0.0, 1.9, 0.0, 0.65, 0.0],
            transmission_stiffness: [0.0; 7],
        }
    }
}

/// `[plate]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlateSpec {
    /// Nominal (registered) point of the plate surface, under the blanket, where the cut starts
    /// (base frame, m). The true plate pivots about this point.
    pub origin_m: [f64; 3],
    /// Heading of the first cut (the nominal x_c) in the base xy plane (deg from base x).
    #[serde(default)]
    pub cut_heading_deg: f64,
    /// Misalignment about y_c (deg): the angle alpha the estimator should find on a cut along x_c.
    #[serde(default)]
    pub misalignment_y_deg: f64,
    /// Misalignment about x_c (deg), applied after the one about y_c.
    #[serde(default)]
    pub misalignment_x_deg: f64,
    /// Offset of the true plate from the nominal one along the nominal normal (m).
    #[serde(default)]
    pub offset_m: f64,
    /// Extent of the stiffness field in plate x and y, centred on the origin (m).
    #[serde(default = "default_plate_size")]
    pub size_m: [f64; 2],
}

fn default_plate_size() -> [f64; 2] {
    [0.8, 0.8]
}

/// One stiffer strip along a tape seam.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SeamSpec {
    /// `"x"`: the strip runs along plate x at plate y = `position_m`; `"y"`: along y at x.
    pub along: String,
    /// Offset of the strip's centre line (m, plate coordinates).
    pub position_m: f64,
    /// Width of the strip (m).
    pub width_m: f64,
    /// Stiffness multiplier at the strip's centre (1.0 = no change).
    pub stiffness_factor: f64,
}

/// `[blanket]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BlanketSpec {
    /// Thickness (m).
    pub thickness_m: f64,
    /// Mean stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Relative std of the smooth random stiffness variation.
    pub variation: f64,
    /// Correlation length of the variation (m).
    pub correlation_length_m: f64,
    /// Damping (N s / m).
    pub damping_n_s_per_m: f64,
    /// Stiffness of the plate past the blanket (N/m).
    pub wall_stiffness_n_per_m: f64,
    /// Friction coefficient mu of `F_t = mu F_n + F_c`.
    pub friction_mu: f64,
    /// Constant cutting friction `F_c` (N).
    pub friction_fc_n: f64,
    /// Tangential stiffness of the stick phase (N/m).
    pub stick_stiffness_n_per_m: f64,
    /// Tangential damping of the stick phase (N s / m).
    pub stick_damping_n_s_per_m: f64,
    /// Grid spacing of the precomputed stiffness field (m).
    pub grid_m: f64,
    /// Seams.
    pub seam: Vec<SeamSpec>,
    /// Std of the blanket's thickness variation over a flat plate (m): the top surface is
    /// wavy (quilting, billowing between tie points). 0 (default) = a flat, uniform blanket.
    pub thickness_variation_m: f64,
    /// Dominant wavelength of the thickness variation (m).
    pub waviness_wavelength_m: f64,
    /// Nonlinear stiffening under compression: the elastic force is `k d (1 + d / s)` for a
    /// compression `d`, so the secant stiffness doubles at `d = s` (m). 0 (default) = linear.
    pub stiffening_m: f64,
    /// Stiffness of a viscoelastic (Maxwell) branch in parallel with the spring (N/m): the
    /// blanket's hysteresis (creep and recovery of the compressed layers). 0 (default) = none.
    pub viscoelastic_stiffness_n_per_m: f64,
    /// Relaxation time of the viscoelastic branch (s).
    pub viscoelastic_tau_s: f64,
    /// Std of the normal-force ripple of the cutting process (N): the blade tearing tape and
    /// netting fibres loads the tool without compressing the blanket. Scaled by the tangential
    /// speed up to 5 mm/s (none at rest). 0 (default) = none.
    pub cutting_ripple_n: f64,
    /// Correlation time of the cutting ripple (s).
    pub cutting_ripple_tau_s: f64,
}

impl Default for BlanketSpec {
    fn default() -> Self {
        Self {
            thickness_m: 0.004,
            stiffness_n_per_m: 12_400.0,
            variation: 0.2,
            correlation_length_m: 0.08,
            damping_n_s_per_m: 25.0,
            wall_stiffness_n_per_m: 4.0e5,
            friction_mu: 0.5,
            friction_fc_n: 1.0,
            stick_stiffness_n_per_m: 1.5e4,
            stick_damping_n_s_per_m: 15.0,
            grid_m: 0.002,
            seam: Vec::new(),
            thickness_variation_m: 0.0,
            waviness_wavelength_m: 0.2,
            stiffening_m: 0.0,
            viscoelastic_stiffness_n_per_m: 0.0,
            viscoelastic_tau_s: 0.5,
            cutting_ripple_n: 0.0,
            cutting_ripple_tau_s: 0.02,
        }
    }
}

/// `[sensor]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Full scale per channel (N, N m) at 16384 counts.
    pub full_scale: [f64; 6],
    /// Constant bias per channel (N, N m).
    pub bias: [f64; 6],
    /// White noise std of force channels (N).
    pub noise_n: f64,
    /// White noise std of moment channels (N m).
    pub noise_nm: f64,
    /// Stationary std of the force drift (N).
    pub drift_n: f64,
    /// Stationary std of the moment drift (N m).
    pub drift_nm: f64,
    /// Drift time constant (s).
    pub drift_tau_s: f64,
    /// Output low-pass cutoff (Hz); 0 disables.
    pub lowpass_hz: f64,
    /// Tool mass (kg).
    pub tool_mass_kg: f64,
    /// Tool centre of mass along the sensor z (m).
    pub tool_com_m: f64,
    /// Sensor origin to cutter tip (m).
    pub tip_m: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            full_scale: [100.0, 100.0, 200.0, 5.0, 5.0, 5.0],
            bias: [0.8, -0.6, 1.5, 0.02, -0.03, 0.01],
            noise_n: 0.02,
            noise_nm: 0.001,
            drift_n: 0.05,
            drift_nm: 0.002,
            drift_tau_s: 60.0,
            lowpass_hz: 500.0,
            tool_mass_kg: 0.145,
            tool_com_m: 0.03,
            tip_m: 0.09,
        }
    }
}

/// `[force]`: desired normal force `mean_n + amplitude_n * sin(2 pi t / period_s)`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ForceSpec {
    /// `"constant"` or `"sinusoid"`.
    pub profile: String,
    /// Mean desired normal force (N, positive pressing).
    pub mean_n: f64,
    /// Amplitude of the sinusoid (N).
    pub amplitude_n: f64,
    /// Period of the sinusoid (s).
    pub period_s: f64,
}

impl Default for ForceSpec {
    fn default() -> Self {
        Self {
            profile: "constant".into(),
            mean_n: 5.0,
            amplitude_n: 0.0,
            period_s: 4.0,
        }
    }
}

/// One segment of the operator's commanded motion, in the cutter frame.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// Duration (s).
    pub duration_s: f64,
    /// Commanded velocity along x_c (m/s).
    #[serde(default)]
    pub vx_mps: f64,
    /// Commanded velocity along y_c (m/s).
    #[serde(default)]
    pub vy_mps: f64,
    /// Rotation rate of the cutter about z_c (deg/s), for turning at corners.
    #[serde(default)]
    pub yaw_rate_deg_s: f64,
}

/// `[operator]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OperatorSpec {
    /// Time the motion profile starts (s); before it the driver tares and makes contact.
    #[serde(default = "default_start")]
    pub start_s: f64,
    /// Speed limit of the operator (m/s).
    #[serde(default = "default_vmax")]
    pub max_speed_mps: f64,
    /// Acceleration limit of the operator's hand (m/s^2).
    #[serde(default = "default_accel")]
    pub max_accel_mps2: f64,
    /// Relative std of the slow random speed modulation.
    #[serde(default)]
    pub speed_jitter: f64,
    /// Time constant of the speed modulation (s).
    #[serde(default = "default_jitter_tau")]
    pub jitter_tau_s: f64,
    /// Std of the lateral wander velocity along y_c (m/s).
    #[serde(default)]
    pub wander_mps: f64,
    /// Time constant of the wander (s).
    #[serde(default = "default_wander_tau")]
    pub wander_tau_s: f64,
    /// Segments, run in order; the profile holds still after the last one.
    pub segment: Vec<SegmentSpec>,
}

fn default_start() -> f64 {
    2.0
}
fn default_vmax() -> f64 {
    0.042
}
fn default_accel() -> f64 {
    0.1
}
fn default_jitter_tau() -> f64 {
    0.8
}
fn default_wander_tau() -> f64 {
    1.5
}

/// The reference driver's oracle correction (a fixture: it uses the true misalignment).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OracleCorrectionSpec {
    /// Start correcting after this time (s).
    pub start_s: f64,
    /// Algorithm 2's vel_max (deg/s).
    pub vel_max_deg_s: f64,
    /// Algorithm 2's upper threshold (deg).
    pub upper_deg: f64,
    /// Algorithm 2's lower threshold (deg).
    pub lower_deg: f64,
}

/// `[driver]`: the reference driver (test fixture, not the flight controller).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DriverSpec {
    /// Start height of the tip above the nominal blanket surface (m).
    pub approach_height_m: f64,
    /// Duration of the sensor tare at the start (s), in free air.
    pub tare_s: f64,
    /// Admittance gain along z_c (m/s per N of force error).
    pub admittance_gain: f64,
    /// Speed limit along z_c (m/s).
    pub max_normal_speed_mps: f64,
    /// Gain of the orientation hold on the measured orientation (1/s).
    pub orientation_gain: f64,
    /// Optional oracle correction about y_c (uses the truth: a fixture only).
    pub oracle_correction: Option<OracleCorrectionSpec>,
}

impl Default for DriverSpec {
    fn default() -> Self {
        Self {
            approach_height_m: 0.003,
            tare_s: 0.3,
            admittance_gain: 0.006,
            max_normal_speed_mps: 0.02,
            orientation_gain: 4.0,
            oracle_correction: None,
        }
    }
}

/// What went wrong with a scenario file.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    Io(String),
    /// TOML syntax or a field of the wrong type or name.
    Parse {
        /// Dotted path of the field at the error's line (empty when there is none), e.g.
        /// `operator.segment[0].duration_s`.
        field: String,
        /// 1-based line (0 when unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// The parser's message (names the field).
        message: String,
    },
    /// A field with a value out of range.
    Invalid {
        /// Dotted path of the field, e.g. `blanket.thickness_m`.
        field: String,
        /// 1-based line of the field (0 when it is not written in the file: a default, or a
        /// property of several fields such as an unreachable plate).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io(m) => write!(f, "cannot read scenario: {m}"),
            ScenarioError::Parse {
                field,
                line,
                column,
                message,
            } => {
                if field.is_empty() {
                    write!(f, "scenario line {line}, column {column}: {message}")
                } else {
                    write!(
                        f,
                        "scenario line {line}, column {column}: field `{field}`: {message}"
                    )
                }
            }
            ScenarioError::Invalid {
                field,
                line,
                message,
            } => {
                if *line > 0 {
                    write!(f, "scenario line {line}: field `{field}`: {message}")
                } else {
                    write!(f, "scenario field `{field}`: {message}")
                }
            }
        }
    }
}

impl std::error::Error for ScenarioError {}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut line = 1;
    let mut col = 1;
    for (i, ch) in text.char_indices() {
        if i >= offset {
            break;
        }
        if ch == '\n' {
            line += 1;
            col = 1;
        } else {
            col += 1;
        }
    }
    (line, col)
}

/// The dotted path of the key written on 1-based line `line` (empty if none).
fn field_at(text: &str, line: usize) -> String {
    let mut table = String::new();
    let mut counts: Vec<(String, usize)> = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if let Some(h) = l.strip_prefix("[[") {
            let name = h.trim_end_matches([']', ' ']).trim().to_string();
            let idx = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, c)) => {
                    *c += 1;
                    *c - 1
                }
                None => {
                    counts.push((name.clone(), 1));
                    0
                }
            };
            table = format!("{name}[{idx}]");
        } else if let Some(h) = l.strip_prefix('[') {
            table = h.split(']').next().unwrap_or("").trim().to_string();
        }
        if n + 1 == line {
            return match l.split_once('=') {
                Some((k, _)) if !l.starts_with('[') => {
                    let k = k.trim();
                    if table.is_empty() {
                        k.to_string()
                    } else {
                        format!("{table}.{k}")
                    }
                }
                _ => String::new(),
            };
        }
    }
    String::new()
}

/// Find the line of a dotted field path such as `blanket.thickness_m` or
/// `operator.segment[2].duration_s` in the TOML text (0 when not written).
fn locate(text: &str, path: &str) -> usize {
    let (table, key) = match path.rfind('.') {
        Some(i) => (&path[..i], &path[i + 1..]),
        None => ("", path),
    };
    let (table, index) = match table.find('[') {
        Some(i) => {
            let idx = table[i + 1..]
                .trim_end_matches(']')
                .parse::<usize>()
                .unwrap_or(0);
            (&table[..i], Some(idx))
        }
        None => (table, None),
    };
    let mut current = String::new();
    let mut count: isize = -1;
    for (n, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if let Some(h) = l.strip_prefix("[[") {
            current = h.trim_end_matches([']', ' ']).trim().to_string();
            if current == table {
                count += 1;
            }
            continue;
        }
        if let Some(h) = l.strip_prefix('[') {
            current = h.split(']').next().unwrap_or("").trim().to_string();
            continue;
        }
        let in_table = current == table && index.is_none_or(|i| count == i as isize);
        if in_table {
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == key {
                    return n + 1;
                }
            }
        }
    }
    0
}

impl Scenario {
    /// Parse and validate a scenario from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let sc: Scenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
            ScenarioError::Parse {
                field: field_at(text, line),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        sc.validate()
            .map_err(|(field, message)| ScenarioError::Invalid {
                line: locate(text, &field),
                field,
                message,
            })?;
        Ok(sc)
    }

    /// Read, parse and validate a scenario file.
    pub fn load(path: &std::path::Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Io(format!("{}: {e}", path.display())))?;
        Self::from_toml_str(&text)
    }

    /// Check value ranges; the error is (dotted field path, message).
    pub fn validate(&self) -> Result<(), (String, String)> {
        fn chk(ok: bool, field: &str, msg: &str) -> Result<(), (String, String)> {
            if ok {
                Ok(())
            } else {
                Err((field.to_string(), msg.to_string()))
            }
        }
        fn pos(x: f64, field: &str) -> Result<(), (String, String)> {
            chk(
                x.is_finite() && x > 0.0,
                field,
                "must be a finite number > 0",
            )
        }
        fn nonneg(x: f64, field: &str) -> Result<(), (String, String)> {
            chk(
                x.is_finite() && x >= 0.0,
                field,
                "must be a finite number >= 0",
            )
        }
        fn fin(x: f64, field: &str) -> Result<(), (String, String)> {
            chk(x.is_finite(), field, "must be finite")
        }
        let r = &self.run;
        chk(
            r.duration_s.is_finite() && r.duration_s > 0.0 && r.duration_s <= 3600.0,
            "run.duration_s",
            "must be in (0, 3600] s",
        )?;
        let s = &self.sim;
        chk(
            (1..=64).contains(&s.substeps),
            "sim.substeps",
            "must be in 1..=64",
        )?;
        let per_ms = s.sensor_rate_hz / 1000.0;
        chk(
            [1.0, 2.0, 4.0, 8.0].contains(&per_ms) && s.substeps % (per_ms as u32) == 0,
            "sim.sensor_rate_hz",
            "must be 1000, 2000, 4000 or 8000 Hz and divide 1000 * sim.substeps",
        )?;
        let a = &self.arm;
        for i in 0..7 {
            pos(a.kp[i], "arm.kp")?;
            nonneg(a.kd[i], "arm.kd")?;
            pos(a.inertia[i], "arm.inertia")?;
            nonneg(a.viscous[i], "arm.viscous")?;
            pos(a.torque_limit[i], "arm.torque_limit")?;
            pos(a.encoder_counts_per_rev[i], "arm.encoder_counts_per_rev")?;
            fin(a.comfort_q[i], "arm.comfort_q")?;
            nonneg(a.transmission_stiffness[i], "arm.transmission_stiffness")?;
            // Stability of the 1 kHz servo (held torque) with explicit integration.
            let dt = 1e-3;
            chk(
                (a.kp[i] / a.inertia[i]).sqrt() * dt < 0.5 && a.kd[i] / a.inertia[i] * dt < 0.5,
                "arm.kp",
                "servo too stiff for the 1 kHz servo: lower the gain or raise arm.inertia",
            )?;
        }
        chk(
            a.calibration_error_m.is_finite() && (0.0..=0.01).contains(&a.calibration_error_m),
            "arm.calibration_error_m",
            "must be in [0, 0.01] m",
        )?;
        chk(
            a.calibration_error_deg.is_finite() && (0.0..=2.0).contains(&a.calibration_error_deg),
            "arm.calibration_error_deg",
            "must be in [0, 2] deg",
        )?;
        let p = &self.plate;
        for x in p.origin_m {
            fin(x, "plate.origin_m")?;
        }
        fin(p.cut_heading_deg, "plate.cut_heading_deg")?;
        chk(
            p.misalignment_y_deg.abs() <= 45.0,
            "plate.misalignment_y_deg",
            "must be within +-45 deg",
        )?;
        chk(
            p.misalignment_x_deg.abs() <= 45.0,
            "plate.misalignment_x_deg",
            "must be within +-45 deg",
        )?;
        chk(
            p.offset_m.abs() <= 0.05,
            "plate.offset_m",
            "must be within +-0.05 m",
        )?;
        pos(p.size_m[0], "plate.size_m")?;
        pos(p.size_m[1], "plate.size_m")?;
        let b = &self.blanket;
        pos(b.thickness_m, "blanket.thickness_m")?;
        pos(b.stiffness_n_per_m, "blanket.stiffness_n_per_m")?;
        chk(
            b.variation.is_finite() && (0.0..=0.5).contains(&b.variation),
            "blanket.variation",
            "must be in [0, 0.5]",
        )?;
        pos(b.correlation_length_m, "blanket.correlation_length_m")?;
        nonneg(b.damping_n_s_per_m, "blanket.damping_n_s_per_m")?;
        chk(
            b.wall_stiffness_n_per_m.is_finite()
                && b.wall_stiffness_n_per_m >= b.stiffness_n_per_m
                && b.wall_stiffness_n_per_m <= 2.0e6,
            "blanket.wall_stiffness_n_per_m",
            "must be at least the blanket stiffness and at most 2e6 N/m",
        )?;
        nonneg(b.friction_mu, "blanket.friction_mu")?;
        nonneg(b.friction_fc_n, "blanket.friction_fc_n")?;
        pos(b.stick_stiffness_n_per_m, "blanket.stick_stiffness_n_per_m")?;
        nonneg(b.stick_damping_n_s_per_m, "blanket.stick_damping_n_s_per_m")?;
        if !(b.thickness_variation_m >= 0.0 && b.thickness_variation_m <= 0.25 * b.thickness_m) {
            return Err((
                "blanket.thickness_variation_m".into(),
                "must be in [0, thickness_m / 4]".into(),
            ));
        }
        pos(b.waviness_wavelength_m, "blanket.waviness_wavelength_m")?;
        nonneg(b.stiffening_m, "blanket.stiffening_m")?;
        nonneg(
            b.viscoelastic_stiffness_n_per_m,
            "blanket.viscoelastic_stiffness_n_per_m",
        )?;
        pos(b.viscoelastic_tau_s, "blanket.viscoelastic_tau_s")?;
        nonneg(b.cutting_ripple_n, "blanket.cutting_ripple_n")?;
        pos(b.cutting_ripple_tau_s, "blanket.cutting_ripple_tau_s")?;
        chk(
            b.grid_m.is_finite() && b.grid_m >= 5e-4 && b.grid_m <= 0.05,
            "blanket.grid_m",
            "must be in [0.0005, 0.05] m",
        )?;
        chk(
            (p.size_m[0] / b.grid_m) * (p.size_m[1] / b.grid_m) <= 4.0e6,
            "blanket.grid_m",
            "grid too fine for plate.size_m (more than 4e6 cells)",
        )?;
        for (i, sm) in b.seam.iter().enumerate() {
            let f = |n: &str| format!("blanket.seam[{i}].{n}");
            chk(
                sm.along == "x" || sm.along == "y",
                &f("along"),
                "must be \"x\" or \"y\"",
            )?;
            fin(sm.position_m, &f("position_m"))?;
            pos(sm.width_m, &f("width_m"))?;
            chk(
                sm.stiffness_factor.is_finite() && (0.2..=5.0).contains(&sm.stiffness_factor),
                &f("stiffness_factor"),
                "must be in [0.2, 5]",
            )?;
        }
        let sn = &self.sensor;
        for x in sn.full_scale {
            pos(x, "sensor.full_scale")?;
        }
        for x in sn.bias {
            fin(x, "sensor.bias")?;
        }
        nonneg(sn.noise_n, "sensor.noise_n")?;
        nonneg(sn.noise_nm, "sensor.noise_nm")?;
        nonneg(sn.drift_n, "sensor.drift_n")?;
        nonneg(sn.drift_nm, "sensor.drift_nm")?;
        pos(sn.drift_tau_s, "sensor.drift_tau_s")?;
        nonneg(sn.lowpass_hz, "sensor.lowpass_hz")?;
        nonneg(sn.tool_mass_kg, "sensor.tool_mass_kg")?;
        fin(sn.tool_com_m, "sensor.tool_com_m")?;
        pos(sn.tip_m, "sensor.tip_m")?;
        let fo = &self.force;
        chk(
            fo.profile == "constant" || fo.profile == "sinusoid",
            "force.profile",
            "must be \"constant\" or \"sinusoid\"",
        )?;
        chk(
            fo.mean_n.is_finite() && fo.mean_n > 0.0 && fo.mean_n <= 50.0,
            "force.mean_n",
            "must be in (0, 50] N",
        )?;
        chk(
            fo.amplitude_n.is_finite() && fo.amplitude_n >= 0.0 && fo.amplitude_n < fo.mean_n,
            "force.amplitude_n",
            "must be >= 0 and below force.mean_n",
        )?;
        pos(fo.period_s, "force.period_s")?;
        let o = &self.operator;
        nonneg(o.start_s, "operator.start_s")?;
        chk(
            o.start_s >= self.driver.tare_s,
            "operator.start_s",
            "must not be before the end of driver.tare_s",
        )?;
        chk(
            o.max_speed_mps.is_finite() && o.max_speed_mps > 0.0 && o.max_speed_mps <= 0.2,
            "operator.max_speed_mps",
            "must be in (0, 0.2] m/s",
        )?;
        pos(o.max_accel_mps2, "operator.max_accel_mps2")?;
        chk(
            o.speed_jitter.is_finite() && (0.0..=1.0).contains(&o.speed_jitter),
            "operator.speed_jitter",
            "must be in [0, 1]",
        )?;
        pos(o.jitter_tau_s, "operator.jitter_tau_s")?;
        chk(
            o.wander_mps.is_finite() && (0.0..=0.01).contains(&o.wander_mps),
            "operator.wander_mps",
            "must be in [0, 0.01] m/s",
        )?;
        pos(o.wander_tau_s, "operator.wander_tau_s")?;
        chk(
            !o.segment.is_empty() && o.segment.len() <= 1000,
            "operator.segment",
            "needs 1..=1000 segments",
        )?;
        for (i, sg) in o.segment.iter().enumerate() {
            let f = |n: &str| format!("operator.segment[{i}].{n}");
            pos(sg.duration_s, &f("duration_s"))?;
            chk(
                sg.vx_mps.is_finite() && sg.vx_mps.abs() <= o.max_speed_mps,
                &f("vx_mps"),
                "must be finite and within operator.max_speed_mps",
            )?;
            chk(
                sg.vy_mps.is_finite() && sg.vy_mps.abs() <= o.max_speed_mps,
                &f("vy_mps"),
                "must be finite and within operator.max_speed_mps",
            )?;
            chk(
                sg.yaw_rate_deg_s.is_finite() && sg.yaw_rate_deg_s.abs() <= 45.0,
                &f("yaw_rate_deg_s"),
                "must be within +-45 deg/s",
            )?;
        }
        let d = &self.driver;
        chk(
            d.approach_height_m.is_finite() && (0.0..=0.05).contains(&d.approach_height_m),
            "driver.approach_height_m",
            "must be in [0, 0.05] m",
        )?;
        pos(d.tare_s, "driver.tare_s")?;
        chk(
            d.admittance_gain.is_finite() && d.admittance_gain > 0.0 && d.admittance_gain <= 0.05,
            "driver.admittance_gain",
            "must be in (0, 0.05] m/s/N",
        )?;
        pos(d.max_normal_speed_mps, "driver.max_normal_speed_mps")?;
        nonneg(d.orientation_gain, "driver.orientation_gain")?;
        if let Some(c) = &d.oracle_correction {
            nonneg(c.start_s, "driver.oracle_correction.start_s")?;
            pos(c.vel_max_deg_s, "driver.oracle_correction.vel_max_deg_s")?;
            pos(c.upper_deg, "driver.oracle_correction.upper_deg")?;
            chk(
                c.lower_deg.is_finite() && c.lower_deg >= 0.0 && c.lower_deg < c.upper_deg,
                "driver.oracle_correction.lower_deg",
                "must be >= 0 and below upper_deg",
            )?;
        }
        Ok(())
    }

    /// Desired normal force at time `t` (N).
    pub fn desired_force(&self, t: f64) -> f64 {
        let f = &self.force;
        if f.profile == "sinusoid" {
            f.mean_n + f.amplitude_n * (2.0 * core::f64::consts::PI * t / f.period_s).sin()
        } else {
            f.mean_n
        }
    }
}
