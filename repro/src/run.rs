//! One closed-loop run of the flight software on the simulator, traced: the registration's
//! samples replayed through extra estimators of other methods and window lengths (the same
//! samples the flight component saw, so each is what the component would have computed with
//! that parameter), the truth, contact, saturation and dig-in.

use registration::{EstimationMethod, Estimator, Method, Params, Update};
use sim::Scenario;
use testbed::run::{FlightRun, Options};

/// An extra estimator to run on the flight component's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Its method.
    pub method: EstimationMethod,
    /// Its window length N_min.
    pub n_min: usize,
}

/// One estimate of a probe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Time (s).
    pub t_s: f64,
    /// alpha_e (deg).
    pub alpha_deg: f64,
    /// The true alpha at that time (deg).
    pub true_alpha_deg: f64,
    /// The applied stiffness (N/m), 0 when not applied (as in the paper's Fig. 9).
    pub k_n_per_m: f64,
}

/// One sample the component saw: position (base), force, cutter z axis, cutter x axis.
pub type RawSample = ([f64; 3], f64, [f64; 3], [f64; 3]);

/// The trace of a run.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Per probe, its estimates.
    pub probes: Vec<Vec<Point>>,
    /// The flight component's own estimates (100 Hz while it has one).
    pub flight: Vec<Point>,
    /// The true alpha every 10 ms: (t, alpha deg).
    pub true_alpha: Vec<(f64, f64)>,
    /// The samples the component saw.
    pub samples: Vec<RawSample>,
    /// Steps with any joint torque saturated.
    pub saturated_steps: u64,
    /// Steps through the blanket onto the plate.
    pub dig_in_steps: u64,
    /// The largest compression as a fraction of the local thickness.
    pub max_compression: f64,
    /// The run's summary (testbed's).
    pub summary: serde_json::Value,
    /// The commanded path length (m).
    pub commanded_m: f64,
    /// The cut distance (m).
    pub cut_m: f64,
    /// The warnings of the run's event log (time, event id, arguments).
    pub warnings: Vec<String>,
}

impl Trace {
    /// The fraction of the commanded path that was cut.
    pub fn cut_fraction(&self) -> f64 {
        if self.commanded_m > 0.0 {
            (self.cut_m / self.commanded_m).min(1.0)
        } else {
            0.0
        }
    }
}

/// The commanded path length of a scenario's operator (m).
pub fn commanded_length(sc: &Scenario) -> f64 {
    sc.operator
        .segment
        .iter()
        .map(|s| s.duration_s * s.vx_mps.hypot(s.vy_mps).min(sc.operator.max_speed_mps))
        .sum()
}

fn axes(q: [f64; 4]) -> [[f64; 3]; 3] {
    registration::math::quat_axes(q)
}

/// Runs `sc` closed loop with `opts` and the probes; `keep_samples` keeps the raw samples.
pub fn run(
    sc: Scenario,
    opts: Options,
    probes: &[Probe],
    keep_samples: bool,
) -> Result<Trace, String> {
    let commanded_m = commanded_length(&sc);
    let mut est: Vec<Box<Estimator>> = probes
        .iter()
        .map(|p| {
            Estimator::new(Params {
                estimation: p.method,
                n_min: p.n_min,
                method: Method::Incremental,
                ..Params::default()
            })
            .map(Box::new)
            .map_err(|e| e.to_string())
        })
        .collect::<Result<_, _>>()?;
    let mut r = FlightRun::with_scenario(sc, opts)?;
    let mut tr = Trace {
        probes: vec![Vec::new(); probes.len()],
        commanded_m,
        ..Trace::default()
    };
    let mut last_t = f64::NEG_INFINITY;
    let mut tick = 0u64;
    while !r.done() {
        r.step();
        tick += 1;
        let truth = r.truth();
        if truth.torque_saturated.iter().any(|s| *s) {
            tr.saturated_steps += 1;
        }
        if truth.dig_in {
            tr.dig_in_steps += 1;
        }
        if truth.in_contact {
            let th = sc_thickness(&r);
            if th > 0.0 {
                tr.max_compression = tr.max_compression.max(truth.penetration_m / th);
            }
        }
        let true_alpha = truth.alpha_deg;
        if tick % 10 == 0 {
            tr.true_alpha.push((r.time_s(), true_alpha));
        }
        let reg = &r.topo.reg.comp;
        let Some(s) = reg.last_sample().copied() else {
            continue;
        };
        if s.t_s <= last_t {
            continue;
        }
        last_t = s.t_s;
        if let Some(e) = reg.last_estimate()
            && e.t_s == s.t_s
        {
            tr.flight.push(Point {
                t_s: s.t_s,
                alpha_deg: e.alpha_e_deg(),
                true_alpha_deg: true_alpha,
                k_n_per_m: e.stiffness_n_per_m().unwrap_or(0.0),
            });
        }
        if keep_samples {
            let a = axes(s.q_cutter_to_base);
            tr.samples.push((s.p_base, s.fz_n, a[2], a[0]));
        }
        for (e, out) in est.iter_mut().zip(tr.probes.iter_mut()) {
            if let Update::Estimate(x) = e.push(s) {
                out.push(Point {
                    t_s: x.t_s,
                    alpha_deg: x.alpha_e_deg(),
                    true_alpha_deg: true_alpha,
                    k_n_per_m: x.stiffness_n_per_m().unwrap_or(0.0),
                });
            }
        }
    }
    for e in r.topo.evlog.comp.recent() {
        if matches!(
            e.severity,
            kernel::Severity::WarningLo | kernel::Severity::WarningHi | kernel::Severity::Fatal
        ) {
            tr.warnings.push(format!(
                "t={:.2}s {:?} id=0x{:x} {:?}",
                e.time.as_secs_f64(),
                e.severity,
                e.id,
                e.args
            ));
        }
    }
    tr.summary = r.summary();
    tr.cut_m = tr.summary["cut_distance_m"].as_f64().unwrap_or(0.0);
    Ok(tr)
}

/// The blanket's nominal thickness of the run (m).
fn sc_thickness(r: &FlightRun) -> f64 {
    r.hardware().sim().plate().thickness()
}
