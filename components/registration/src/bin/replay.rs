//! `replay FILE.csv [options]`: runs a recorded CSV (columns t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz
//! in any order, others ignored) through the registration estimator and prints one JSON line per
//! estimate, then a summary line. Every estimator parameter has an option; defaults are Table I.

use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use registration::replay::{estimate_json, estimate_json_extended, parse_csv, run, summary_json};
use registration::{DistanceMode, EstimationMethod, Method, Params};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum MethodArg {
    /// No stiffness compensation.
    None,
    /// The paper as printed (Algorithm 1, eq. 1, plain regression, no plane branch).
    Paper,
    /// The project's best: joint fit of tilt and compliance on positions (the default).
    Best,
    /// The former default: slope-corrected difference fit and the plane branch.
    SlopeCorrected,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Mode {
    Euclidean,
    Tangential,
    AlongXc,
}

/// Replay a CSV of cutter pose and normal force through the online registration estimator.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The CSV file.
    file: std::path::PathBuf,
    /// l_min: minimum distance between accepted samples (m).
    #[arg(long)]
    l_min: Option<f64>,
    /// How l_min is measured.
    #[arg(long, value_enum)]
    distance_mode: Option<Mode>,
    /// N_min: window length (samples, 8..=1024).
    #[arg(long)]
    n_min: Option<usize>,
    /// f_nom: nominal force for the shift (N).
    #[arg(long, allow_negative_numbers = true)]
    f_nom: Option<f64>,
    /// alpha_upper (deg).
    #[arg(long)]
    alpha_upper: Option<f64>,
    /// alpha_lower (deg).
    #[arg(long)]
    alpha_lower: Option<f64>,
    /// vel_max (deg/s).
    #[arg(long)]
    vel_max: Option<f64>,
    /// The estimation method (default best).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Turn stiffness compensation off (with any method; `--method none` also turns it off).
    #[arg(long)]
    no_compensation: bool,
    /// The paper's plain regression of dz on df: an alias of `--method paper`.
    #[arg(long, conflicts_with = "method")]
    paper_stiffness_fit: bool,
    /// Correlation threshold on |r| of (dz, df).
    #[arg(long)]
    corr_threshold: Option<f64>,
    /// Smallest plausible stiffness (N/m).
    #[arg(long)]
    k_min: Option<f64>,
    /// Largest plausible stiffness (N/m).
    #[arg(long)]
    k_max: Option<f64>,
    /// Smallest RMS spread along the cutting direction for an estimate (m).
    #[arg(long)]
    min_spread: Option<f64>,
    /// Largest lambda_2/lambda_1 for a straight-cut estimate.
    #[arg(long)]
    max_lateral_ratio: Option<f64>,
    /// Smallest RMS lateral spread for the full normal (m).
    #[arg(long)]
    observe_spread: Option<f64>,
    /// Largest sigma of the rotation about x_c for the full normal (deg).
    #[arg(long)]
    observe_max_sigma: Option<f64>,
    /// Largest yaw of a straight cut from x_c (deg).
    #[arg(long)]
    max_cut_yaw: Option<f64>,
    /// Unmodelled surface offset added to the uncertainty (m).
    #[arg(long)]
    model_error: Option<f64>,
    /// Reject samples with a |coordinate| above this (m).
    #[arg(long)]
    max_abs_position: Option<f64>,
    /// Reject samples with |f_z| above this (N).
    #[arg(long)]
    max_abs_force: Option<f64>,
    /// Reject quaternions whose norm is off 1 by more than this.
    #[arg(long)]
    quat_norm_tol: Option<f64>,
    /// Use the O(1) incremental estimator instead of the paper's SVD.
    #[arg(long)]
    incremental: bool,
    /// Append the extensions to every estimate line (alpha_sigma_deg, beta_deg, beta_sigma_deg,
    /// observability, normal_base, vel_corr_x_deg_s, window_len) after the documented keys.
    #[arg(long)]
    extended: bool,
}

fn params(a: &Args) -> Params {
    let mut p = Params::default();
    let set = |dst: &mut f64, v: Option<f64>| {
        if let Some(v) = v {
            *dst = v;
        }
    };
    set(&mut p.l_min_m, a.l_min);
    set(&mut p.f_nom_n, a.f_nom);
    set(&mut p.alpha_upper_deg, a.alpha_upper);
    set(&mut p.alpha_lower_deg, a.alpha_lower);
    set(&mut p.vel_max_deg_s, a.vel_max);
    set(&mut p.corr_threshold, a.corr_threshold);
    set(&mut p.k_min_n_per_m, a.k_min);
    set(&mut p.k_max_n_per_m, a.k_max);
    set(&mut p.min_spread_m, a.min_spread);
    set(&mut p.max_lateral_ratio, a.max_lateral_ratio);
    set(&mut p.observe_spread_m, a.observe_spread);
    set(&mut p.observe_max_sigma_deg, a.observe_max_sigma);
    set(&mut p.max_cut_yaw_deg, a.max_cut_yaw);
    set(&mut p.model_error_m, a.model_error);
    set(&mut p.max_abs_position_m, a.max_abs_position);
    set(&mut p.max_abs_force_n, a.max_abs_force);
    set(&mut p.quat_norm_tol, a.quat_norm_tol);
    if let Some(n) = a.n_min {
        p.n_min = n;
    }
    if let Some(m) = a.distance_mode {
        p.distance_mode = match m {
            Mode::Euclidean => DistanceMode::Euclidean,
            Mode::Tangential => DistanceMode::Tangential,
            Mode::AlongXc => DistanceMode::AlongXc,
        };
    }
    p.compensation = !a.no_compensation;
    p.estimation = match a.method {
        Some(MethodArg::None) => EstimationMethod::None,
        Some(MethodArg::Paper) => EstimationMethod::Paper,
        Some(MethodArg::Best) => EstimationMethod::Best,
        Some(MethodArg::SlopeCorrected) => EstimationMethod::SlopeCorrected,
        None if a.paper_stiffness_fit => EstimationMethod::Paper,
        None => EstimationMethod::Best,
    };
    if a.incremental {
        p.method = Method::Incremental;
    }
    p
}

fn main() -> ExitCode {
    let args = Args::parse();
    let text = match std::fs::read_to_string(&args.file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            return ExitCode::from(2);
        }
    };
    let samples = match parse_csv(&text) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            return ExitCode::from(2);
        }
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    use std::io::Write;
    let mut write_failed = false;
    let line = if args.extended {
        estimate_json_extended
    } else {
        estimate_json
    };
    let summary = run(&samples, params(&args), |e| {
        if writeln!(out, "{}", line(e)).is_err() {
            write_failed = true;
        }
    });
    match summary {
        Ok(s) => {
            if writeln!(out, "{}", summary_json(&s)).is_err()
                || out.flush().is_err()
                || write_failed
            {
                eprintln!("error: cannot write to stdout");
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
