//! The simulated hardware: the simulator ([`Sim`]) behind [`wam::ArmHardware`], the trait a
//! real WAM/JR3 driver implements, plus what only a test bed has: the truth (what no flight
//! sensor sees) and fault injection (sensor NaN, sensor stale, encoder stale, encoder NaN),
//! driven from outside through this Rust API, never through flight commands.

use sim::{Scenario, ScenarioError, Sim, Truth};
use wam::{ArmHardware, FtCounts, JointCmd, JointFeedback, Refusal};

/// A fault the test bed can inject at the hardware boundary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// One F/T count (F_z) reads NaN.
    SensorNan = 1,
    /// The F/T reading repeats (its counter stops).
    SensorStale = 2,
    /// The encoder reading repeats (its counter stops).
    EncoderStale = 3,
    /// One encoder (joint 4) reads NaN.
    EncoderNan = 4,
}

impl FaultKind {
    /// Every kind, in code order.
    pub const ALL: [FaultKind; 4] = [
        Self::SensorNan,
        Self::SensorStale,
        Self::EncoderStale,
        Self::EncoderNan,
    ];

    /// The kind's name (the test bed's dictionary).
    pub const fn name(self) -> &'static str {
        match self {
            Self::SensorNan => "SENSOR_NAN",
            Self::SensorStale => "SENSOR_STALE",
            Self::EncoderStale => "ENCODER_STALE",
            Self::EncoderNan => "ENCODER_NAN",
        }
    }

    /// What it does.
    pub const fn description(self) -> &'static str {
        match self {
            Self::SensorNan => "the F/T sensor's F_z count reads NaN",
            Self::SensorStale => "the F/T reading repeats (its sample counter stops)",
            Self::EncoderStale => "the encoder reading repeats (its sample counter stops)",
            Self::EncoderNan => "joint 4's encoder reads NaN",
        }
    }

    /// The kind of a code (1..=4).
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u8 == code)
    }
}

/// The longest injected fault (s).
pub const MAX_FAULT_S: f64 = 3600.0;

/// The simulator as the flight software's hardware.
pub struct SimHardware {
    sim: Box<Sim>,
    fault: Option<FaultKind>,
    fault_until_s: f64,
    fb: JointFeedback,
    ft: FtCounts,
}

impl SimHardware {
    /// The simulator of `scenario`, its arm at the scenario's start posture.
    pub fn new(scenario: &Scenario) -> Result<Self, ScenarioError> {
        let sim = Box::new(Sim::new(scenario)?);
        let fb = ArmHardware::feedback(&*sim);
        let ft = ArmHardware::ft_counts(&*sim);
        Ok(Self {
            sim,
            fault: None,
            fault_until_s: 0.0,
            fb,
            ft,
        })
    }

    /// The simulator (truth, the nominal model, the sensor's calibration).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The truth now.
    pub fn truth(&self) -> Truth {
        self.sim.truth()
    }

    /// Injects `kind` for `duration_s` of simulated time (replacing any other).
    pub fn inject(&mut self, kind: FaultKind, duration_s: f64) -> Result<(), String> {
        if !duration_s.is_finite() || !(0.0..=MAX_FAULT_S).contains(&duration_s) {
            return Err(format!(
                "fault duration {duration_s} s outside 0..={MAX_FAULT_S}"
            ));
        }
        self.fault = Some(kind);
        self.fault_until_s = self.sim.time_s() + duration_s;
        Ok(())
    }

    /// Clears every injected fault.
    pub fn clear_faults(&mut self) {
        self.fault = None;
    }

    /// The fault active now, if any.
    pub fn active_fault(&self) -> Option<FaultKind> {
        self.fault
            .filter(|_| self.sim.time_s() < self.fault_until_s)
    }
}

impl ArmHardware for SimHardware {
    /// One 1 ms step of the simulator; then the readings, with the injected fault applied.
    fn cycle(&mut self, cmd: &JointCmd) -> Result<(), Refusal> {
        let r = ArmHardware::cycle(&mut *self.sim, cmd);
        let mut fb = ArmHardware::feedback(&*self.sim);
        let mut ft = ArmHardware::ft_counts(&*self.sim);
        match self.active_fault() {
            Some(FaultKind::SensorNan) => ft.counts[2] = f64::NAN,
            Some(FaultKind::SensorStale) => ft = self.ft,
            Some(FaultKind::EncoderStale) => fb = self.fb,
            Some(FaultKind::EncoderNan) => fb.q[3] = f64::NAN,
            None => {}
        }
        self.fb = fb;
        self.ft = ft;
        r
    }

    fn feedback(&self) -> JointFeedback {
        self.fb
    }

    fn ft_counts(&self) -> FtCounts {
        self.ft
    }
}

/// One truth channel of the test bed.
#[derive(Clone, Copy, Debug)]
pub struct TruthChannel {
    /// Its name.
    pub name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
    /// Its value in a truth sample.
    pub value: fn(&Truth) -> f64,
}

/// The test bed's truth channels (what no flight sensor sees), in CSV order.
pub const TRUTH_CHANNELS: &[TruthChannel] = &[
    TruthChannel {
        name: "TRUE_ALPHA_DEG",
        unit: "deg",
        description: "True misalignment about y_c.",
        value: |t| t.alpha_deg,
    },
    TruthChannel {
        name: "TRUE_BETA_DEG",
        unit: "deg",
        description: "True misalignment about x_c.",
        value: |t| t.beta_deg,
    },
    TruthChannel {
        name: "TRUE_NORMAL_N",
        unit: "N",
        description: "True normal force.",
        value: |t| t.normal_force_n,
    },
    TruthChannel {
        name: "TRUE_FRICTION_N",
        unit: "N",
        description: "True friction force.",
        value: |t| t.friction_force_n,
    },
    TruthChannel {
        name: "PENETRATION_MM",
        unit: "mm",
        description: "Penetration into the blanket.",
        value: |t| t.penetration_m * 1e3,
    },
    TruthChannel {
        name: "K_LOCAL",
        unit: "N/m",
        description: "Local blanket stiffness.",
        value: |t| t.k_local_n_per_m,
    },
    TruthChannel {
        name: "IN_CONTACT",
        unit: "",
        description: "In contact (1).",
        value: |t| f64::from(u8::from(t.in_contact)),
    },
    TruthChannel {
        name: "DUG_IN",
        unit: "",
        description: "Dug in (1).",
        value: |t| f64::from(u8::from(t.dig_in)),
    },
    TruthChannel {
        name: "TRUE_TIP_X",
        unit: "m",
        description: "True tip x.",
        value: |t| t.tip.p.x,
    },
    TruthChannel {
        name: "TRUE_TIP_Y",
        unit: "m",
        description: "True tip y.",
        value: |t| t.tip.p.y,
    },
    TruthChannel {
        name: "TRUE_TIP_Z",
        unit: "m",
        description: "True tip z.",
        value: |t| t.tip.p.z,
    },
];

/// The test bed's dictionary: its truth channels and fault kinds (apart from the flight
/// dictionary, which has neither).
pub fn dictionary() -> serde_json::Value {
    let channels: Vec<serde_json::Value> = TRUTH_CHANNELS
        .iter()
        .map(|c| serde_json::json!({"name": c.name, "unit": c.unit, "description": c.description}))
        .collect();
    let faults: Vec<serde_json::Value> = FaultKind::ALL
        .iter()
        .map(|k| serde_json::json!({"code": *k as u8, "name": k.name(), "description": k.description()}))
        .collect();
    serde_json::json!({
        "testbed": "SimHardware",
        "truth_channels": channels,
        "fault_kinds": faults,
    })
}
