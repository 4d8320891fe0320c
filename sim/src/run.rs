//! Running a scenario with the reference driver: the loop behind `sim run`, the CSV writer and
//! the run summary.
//!
//! CSV columns, in order: [`CSV_FLIGHT_COLUMNS`] (what the flight side sees) then
//! [`CSV_TRUTH_COLUMNS`] (ground truth). Rows start after the sensor tare.

use crate::driver::{DriverStats, ReferenceDriver};
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::{Sim, SimError};
use std::io::Write;

/// The flight-side columns, first in the CSV (the registration replay reads them).
pub const CSV_FLIGHT_COLUMNS: &str = "t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz";

/// The truth columns that follow.
pub const CSV_TRUTH_COLUMNS: &str = "true_alpha_deg,true_beta_deg,true_fz_n,true_fn_n,\
true_ft_n,k_local_n_per_m,penetration_m,in_contact,dig_in,slipping,f_des_n,true_px_m,true_py_m,\
true_pz_m";

/// Errors of a run.
#[derive(Debug)]
pub enum RunError {
    /// The scenario is bad.
    Scenario(ScenarioError),
    /// The simulator refused a command (a driver bug).
    Sim(SimError),
    /// Writing the CSV failed.
    Io(std::io::Error),
    /// The CSV rate does not divide 1000 Hz.
    BadRate(f64),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Scenario(e) => write!(f, "{e}"),
            RunError::Sim(e) => write!(f, "simulator refused a command: {e}"),
            RunError::Io(e) => write!(f, "writing CSV: {e}"),
            RunError::BadRate(r) => {
                write!(
                    f,
                    "--csv-rate-hz {r} must divide 1000 Hz (e.g. 100, 200, 500, 1000)"
                )
            }
        }
    }
}

impl std::error::Error for RunError {}

/// Figures of one run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    /// Scenario name.
    pub name: String,
    /// Seed.
    pub seed: u64,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Steps (1 ms ticks).
    pub steps: u64,
    /// CSV rows written.
    pub csv_rows: u64,
    /// Ticks with a dig-in.
    pub dig_in_ticks: u64,
    /// Ticks in contact, after the operator's start.
    pub contact_ticks: u64,
    /// Ticks after the operator's start.
    pub active_ticks: u64,
    /// Largest penetration (m).
    pub max_penetration_m: f64,
    /// Mean and std of the true normal force while in contact after the start (N).
    pub mean_fz_n: f64,
    /// See `mean_fz_n`.
    pub std_fz_n: f64,
    /// Largest |true fz - f_des| in contact after the start (N).
    pub max_force_error_n: f64,
    /// Ticks with a joint at a hard stop.
    pub limit_ticks: u64,
    /// Ticks with a saturated servo torque.
    pub torque_sat_ticks: u64,
    /// Ticks with a saturated sensor channel.
    pub ft_sat_ticks: u64,
    /// Smallest distance of any joint to its limit over the run (rad).
    pub min_limit_margin_rad: f64,
    /// True alpha at the start of the motion and at the end (deg).
    pub alpha_start_deg: f64,
    /// See `alpha_start_deg`.
    pub alpha_end_deg: f64,
    /// Path length of the true tip after the start (m).
    pub path_m: f64,
    /// Largest speed of the true tip after the start, averaged over 10 ms (m/s).
    pub max_speed_mps: f64,
    /// Driver counters.
    pub driver: DriverStats,
}

/// Run a scenario with the reference driver, writing the CSV (if given) at `csv_rate_hz`.
pub fn run_scenario(
    sc: &Scenario,
    mut csv: Option<&mut dyn Write>,
    csv_rate_hz: f64,
) -> Result<RunSummary, RunError> {
    let every = 1000.0 / csv_rate_hz;
    if !(every.is_finite() && every >= 1.0 && (every - every.round()).abs() < 1e-9) {
        return Err(RunError::BadRate(csv_rate_hz));
    }
    let every = every.round() as u64;
    let mut sim = Sim::new(sc).map_err(RunError::Scenario)?;
    let mut drv = ReferenceDriver::new(sc, &sim);
    if let Some(w) = csv.as_mut() {
        writeln!(w, "{CSV_FLIGHT_COLUMNS},{CSV_TRUTH_COLUMNS}").map_err(RunError::Io)?;
    }
    let n_steps = (sc.run.duration_s * 1000.0).round() as u64;
    let mut s = RunSummary {
        name: sc.run.name.clone(),
        seed: sc.run.seed,
        min_limit_margin_rad: f64::INFINITY,
        ..RunSummary::default()
    };
    let (mut sum_f, mut sum_f2) = (0.0, 0.0);
    let mut tr = sim.truth();
    let mut last_p = tr.tip.p;
    let mut p10 = last_p;
    let limits = sim.nominal_model().limits;
    for _ in 0..n_steps {
        let t = sim.time_s();
        let cmd = drv.update(t, sim.joint_state(), sim.ft_raw(), tr.alpha_deg);
        sim.step(&cmd).map_err(RunError::Sim)?;
        tr = sim.truth();
        let t = sim.time_s();
        if tr.dig_in {
            s.dig_in_ticks += 1;
        }
        s.max_penetration_m = s.max_penetration_m.max(tr.penetration_m);
        if tr.at_limit.iter().any(|&b| b) {
            s.limit_ticks += 1;
        }
        if tr.torque_saturated.iter().any(|&b| b) {
            s.torque_sat_ticks += 1;
        }
        if sim.ft_raw().saturated.iter().any(|&b| b) {
            s.ft_sat_ticks += 1;
        }
        for i in 0..crate::N_JOINTS {
            let m = (tr.q[i] - limits[i].min).min(limits[i].max - tr.q[i]);
            s.min_limit_margin_rad = s.min_limit_margin_rad.min(m);
        }
        if t >= sc.operator.start_s {
            if s.active_ticks == 0 {
                s.alpha_start_deg = tr.alpha_deg;
            }
            s.active_ticks += 1;
            s.path_m += (tr.tip.p - last_p).norm();
            if s.active_ticks % 10 == 0 {
                s.max_speed_mps = s.max_speed_mps.max((tr.tip.p - p10).norm() / 0.01);
            }
            if tr.in_contact {
                s.contact_ticks += 1;
                sum_f += tr.normal_force_n;
                sum_f2 += tr.normal_force_n * tr.normal_force_n;
                let e = (tr.normal_force_n - sc.desired_force(t)).abs();
                s.max_force_error_n = s.max_force_error_n.max(e);
            }
        }
        last_p = tr.tip.p;
        if s.active_ticks % 10 == 0 {
            p10 = tr.tip.p;
        }
        if let (Some(w), true) = (csv.as_mut(), drv.last_measurement().is_some()) {
            if sim.steps() % every == 0 {
                // The flight-side view of the readings at this row's time (same as the truth).
                let m = drv.measure_now(sim.joint_state(), sim.ft_raw());
                let q = m.tip.quaternion_wxyz();
                // Contact force along the true z_c (what a perfect sensor would give as fz_n).
                let f = nalgebra::Vector3::from(tr.contact_force);
                let true_fz = f.dot(&tr.tip.r.column(2));
                writeln!(
                    w,
                    "{:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    t,
                    m.tip.p.x,
                    m.tip.p.y,
                    m.tip.p.z,
                    m.fz_n,
                    q[0],
                    q[1],
                    q[2],
                    q[3],
                    tr.alpha_deg,
                    tr.beta_deg,
                    true_fz,
                    tr.normal_force_n,
                    tr.friction_force_n,
                    tr.k_local_n_per_m,
                    tr.penetration_m,
                    u8::from(tr.in_contact),
                    u8::from(tr.dig_in),
                    u8::from(tr.slipping),
                    sc.desired_force(t),
                    tr.tip.p.x,
                    tr.tip.p.y,
                    tr.tip.p.z,
                )
                .map_err(RunError::Io)?;
                s.csv_rows += 1;
            }
        }
    }
    s.alpha_end_deg = tr.alpha_deg;
    s.sim_seconds = sim.time_s();
    s.steps = sim.steps();
    if s.contact_ticks > 0 {
        let n = s.contact_ticks as f64;
        s.mean_fz_n = sum_f / n;
        s.std_fz_n = (sum_f2 / n - s.mean_fz_n * s.mean_fz_n).max(0.0).sqrt();
    }
    s.driver = drv.stats();
    Ok(s)
}
