//! The flight software of the robot, closed loop on the simulated hardware of the test bed.
//!
//! ```text
//! flight --sim SCENARIO.toml [--seconds S] [--telemetry-csv FILE] [--csv-rate-hz R]
//!        [--realtime] [--no-correction] [--no-compensation] [--vel-max-deg-s V] [--human]
//!        [--link URL [--key FILE] [--uplink CH] [--downlink CH] [--embedded-operator]]
//!        [--gds HOST:PORT] [--one-thread] [--rt-priority P] [--cpus LIST] [--mlockall]
//! flight dictionary [--format native|fprime]  # the flight deployment's dictionary (no
//!                               # simulator entry); fprime: as an F Prime JSON dictionary
//!                               # for the F Prime GDS
//! flight testbed-dictionary     # the test bed's: truth channels and fault kinds
//! flight topology --dot         # the flight deployment drawn for Graphviz
//! ```
//!
//! With `--link URL` the flight software talks to the ground over LCM (uplink frames on
//! `FSW_UPLINK`, downlink frames on `FSW_DOWNLINK`, authenticated with the key file,
//! default `link.key`), in real time; without it, the closed loop's in-process link.
//! With `--gds HOST:PORT` it also connects to an F Prime GDS (`fprime-gds -n
//! --dictionary D.json --framing-selection fprime --ip-address HOST --ip-port PORT`, with
//! `D.json` from `flight dictionary --format fprime`) as its TCP client, speaking F Prime
//! framing and packets, and reconnects if the GDS goes away.
//! In real time each rate group runs on its own thread (the 1 kHz group preempts the
//! others): `--rt-priority P` asks SCHED_FIFO priority P for the 1 kHz group (one less for
//! each slower group; refused: normal scheduling and a WARNING_LO event), `--cpus 0,1`
//! pins group i to the i-th CPU of the list (cycling), `--mlockall` locks the process's
//! memory; `--one-thread` runs every group on one thread instead (the comparison; also
//! what `--telemetry-csv` uses). The summary's `realtime` has each group's figures.
//! The last line printed is a JSON summary of the run.

use testbed::SimFlight;
use testbed::run::{LinkOptions, Options, run};

fn usage() -> ! {
    eprintln!(
        "usage: flight --sim SCENARIO.toml [--seconds S] [--telemetry-csv FILE] [--csv-rate-hz R] \
         [--realtime] [--no-correction] [--no-compensation] [--vel-max-deg-s V] [--human] [--link URL [--key FILE] [--uplink CH] [--downlink CH] [--embedded-operator]] [--gds HOST:PORT] [--one-thread] [--rt-priority P] [--cpus LIST] [--mlockall]\n       flight dictionary [--format native|fprime]\n       flight testbed-dictionary\n       flight topology --dot"
    );
    std::process::exit(2)
}

fn value<T: std::str::FromStr>(args: &[String], i: usize, name: &str) -> T {
    match args.get(i + 1).map(|s| s.parse::<T>()) {
        Some(Ok(v)) => v,
        _ => {
            eprintln!("flight: {name} needs a valid value");
            usage()
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("dictionary") {
        let d = match (
            args.get(1).map(String::as_str),
            args.get(2).map(String::as_str),
        ) {
            (None, _) | (Some("--format"), Some("native")) => SimFlight::dictionary(),
            (Some("--format"), Some("fprime")) => SimFlight::fprime_dictionary(),
            _ => usage(),
        };
        println!("{}", serde_json::to_string_pretty(&d).unwrap_or_default());
        return;
    }
    if args.first().map(String::as_str) == Some("testbed-dictionary") {
        println!(
            "{}",
            serde_json::to_string_pretty(&testbed::hardware::dictionary()).unwrap_or_default()
        );
        return;
    }
    if args.first().map(String::as_str) == Some("topology") {
        if args.get(1).map(String::as_str) == Some("--dot") {
            print!("{}", SimFlight::topology_dot());
            return;
        }
        usage()
    }
    let mut scenario = None;
    let mut opts = Options::new("");
    let mut human = false;
    let mut link: Option<LinkOptions> = None;
    let mut key = None;
    let (mut up, mut down, mut embedded) = (None, None, false);
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--sim" => {
                scenario = Some(value::<String>(&args, i, "--sim"));
                i += 1;
            }
            "--seconds" => {
                opts.seconds = Some(value(&args, i, "--seconds"));
                i += 1;
            }
            "--telemetry-csv" => {
                opts.telemetry_csv = Some(value::<String>(&args, i, "--telemetry-csv").into());
                i += 1;
            }
            "--csv-rate-hz" => {
                opts.csv_rate_hz = value(&args, i, "--csv-rate-hz");
                i += 1;
            }
            "--vel-max-deg-s" => {
                opts.vel_max_deg_s = Some(value(&args, i, "--vel-max-deg-s"));
                i += 1;
            }
            "--link" => {
                link = Some(LinkOptions::new(
                    &value::<String>(&args, i, "--link"),
                    "link.key",
                ));
                i += 1;
            }
            "--key" => {
                key = Some(value::<String>(&args, i, "--key"));
                i += 1;
            }
            "--uplink" => {
                up = Some(value::<String>(&args, i, "--uplink"));
                i += 1;
            }
            "--downlink" => {
                down = Some(value::<String>(&args, i, "--downlink"));
                i += 1;
            }
            "--gds" => {
                opts.gds = Some(value::<String>(&args, i, "--gds"));
                i += 1;
            }
            "--embedded-operator" => embedded = true,
            "--realtime" => opts.realtime = true,
            "--one-thread" => opts.rt.one_thread = true,
            "--mlockall" => opts.rt.threads.lock_memory = true,
            "--rt-priority" => {
                opts.rt.threads.fifo_priority = Some(value::<i32>(&args, i, "--rt-priority"));
                i += 1;
            }
            "--cpus" => {
                let list: String = value(&args, i, "--cpus");
                let cpus: Result<Vec<usize>, _> = list.split(',').map(str::parse).collect();
                match cpus {
                    Ok(c) if !c.is_empty() => opts.rt.threads.cpus = c,
                    _ => {
                        eprintln!("flight: --cpus needs a comma-separated list of CPU numbers");
                        usage()
                    }
                }
                i += 1;
            }
            "--no-correction" => opts.correction = false,
            "--no-compensation" => opts.compensation = false,
            "--human" => human = true,
            "-h" | "--help" => usage(),
            other => {
                eprintln!("flight: unknown argument {other}");
                usage()
            }
        }
        i += 1;
    }
    let Some(scenario) = scenario else { usage() };
    opts.scenario = scenario.into();
    if let Some(mut l) = link {
        if let Some(k) = key {
            l.key = k.into();
        }
        if let Some(u) = up {
            l.uplink = u;
        }
        if let Some(d) = down {
            l.downlink = d;
        }
        l.embedded_operator = embedded;
        opts.link = Some(l);
    } else if key.is_some() || up.is_some() || down.is_some() {
        eprintln!("flight: --key, --uplink and --downlink need --link");
        usage()
    }
    match run(opts) {
        Ok(summary) => {
            if human {
                print_human(&summary);
            }
            println!("{summary}");
        }
        Err(e) => {
            eprintln!("flight: {e}");
            std::process::exit(1);
        }
    }
}

fn print_human(s: &serde_json::Value) {
    let f = |k: &str| s[k].as_f64().map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "flight software, closed loop on the simulated hardware: scenario {}",
        s["scenario"]
    );
    println!(
        "  simulated {} s in {} s of wall time ({}x real time)",
        f("sim_seconds"),
        f("wall_seconds"),
        f("real_time_factor")
    );
    println!("  correction: {}", s["correction"]);
    println!(
        "  misalignment about y_c: estimated {} deg, true {} deg at the end",
        f("final_alpha_e_deg"),
        f("final_true_misalignment_deg")
    );
    println!(
        "  largest true misalignment over the last 10 s: {} deg",
        f("max_abs_true_misalignment_last_10s_deg")
    );
    println!(
        "  normal force RMS error while cutting: {} N (measured), {} N (true)",
        f("force_rms_error_n"),
        f("true_force_rms_error_n")
    );
    println!(
        "  cut {} m; {} estimates",
        f("cut_distance_m"),
        s["estimates"]
    );
    println!("  faults: {}", s["faults"]);
    println!("  events: {}", s["events"]);
}
