//! Physics tests: static press, friction, servos, limits, sensor gravity, command rejection,
//! encoder quantization, dig-in, stiffness field.

// Test helpers may fail loudly: a failure is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{parse, scenario_text, still};
use sim::driver::ReferenceDriver;
use sim::kinematics::{N_JOINTS, rot_x, rot_y};
use sim::{JointCommand, Sim, SimError};

/// Run the reference driver for `ms` ticks.
fn drive(sim: &mut Sim, drv: &mut ReferenceDriver, ms: usize) {
    for _ in 0..ms {
        let cmd = drv.update(
            sim.time_s(),
            sim.joint_state(),
            sim.ft_raw(),
            sim.truth().alpha_deg,
        );
        sim.step(&cmd).unwrap();
    }
}

#[test]
fn static_press_gives_f_equal_k_delta() {
    for quiet in [true, false] {
        let sc = still(quiet);
        let mut sim = Sim::new(&sc).unwrap();
        let mut drv = ReferenceDriver::new(&sc, &sim);
        drive(&mut sim, &mut drv, 4000);
        let tr = sim.truth();
        assert!(tr.in_contact && !tr.dig_in);
        // Settled: the damping term is negligible, so F = k * delta.
        let kd = tr.k_local_n_per_m * tr.penetration_m;
        assert!(
            (tr.normal_force_n - kd).abs() < 0.02,
            "{} vs {kd}",
            tr.normal_force_n
        );
        // And the driver held the desired 5 N.
        assert!(
            (tr.normal_force_n - 5.0).abs() < 0.3,
            "{}",
            tr.normal_force_n
        );
        // What the sensor says (bias and weight removed) agrees within the noise and drift.
        let m = drv.measure_now(sim.joint_state(), sim.ft_raw());
        let tol = if quiet { 0.02 } else { 0.3 };
        assert!(
            (m.fz_n - kd).abs() < tol,
            "sensor {} vs k*delta {kd}",
            m.fz_n
        );
        // Penetration is 0.3 .. 0.6 mm at about 5 N on ~12.4 kN/m.
        assert!(
            tr.penetration_m > 2.5e-4 && tr.penetration_m < 7e-4,
            "{}",
            tr.penetration_m
        );
    }
}

#[test]
fn friction_opposes_the_motion_and_follows_mu_fn_plus_fc() {
    let sc = parse(&scenario_text(
        "[[operator.segment]]\nduration_s = 4.0\nvx_mps = 0.01\n[[operator.segment]]\nduration_s = 4.0\nvx_mps = -0.01\n",
        true,
    ));
    let mut sim = Sim::new(&sc).unwrap();
    let mut drv = ReferenceDriver::new(&sc, &sim);
    drive(&mut sim, &mut drv, 1500);
    let mut checked = 0;
    let mut last = sim.truth().tip.p;
    for _ in 0..8000 {
        let cmd = drv.update(
            sim.time_s(),
            sim.joint_state(),
            sim.ft_raw(),
            sim.truth().alpha_deg,
        );
        sim.step(&cmd).unwrap();
        let tr = sim.truth();
        let v = (tr.tip.p - last) / 1e-3;
        last = tr.tip.p;
        if tr.slipping && v.norm() > 0.005 {
            let n = nalgebra::Vector3::from(tr.plate_normal);
            let f = nalgebra::Vector3::from(tr.contact_force);
            let ft = f - n * n.dot(&f);
            let vt = v - n * n.dot(&v);
            // Opposes the motion: nearly anti-parallel.
            let cos = ft.dot(&vt) / (ft.norm() * vt.norm());
            assert!(cos < -0.95, "friction not against the motion: cos {cos}");
            let expect = 0.5 * tr.normal_force_n + 1.0;
            assert!(
                (ft.norm() - expect).abs() < 1e-9 * expect.max(1.0) + 1e-9,
                "{} vs {expect}",
                ft.norm()
            );
            checked += 1;
        }
    }
    assert!(checked > 3000, "too few slipping samples: {checked}");
}

#[test]
fn friction_sticks_below_the_threshold_and_resists_small_pushes() {
    use sim::noise::Noise;
    use sim::plate::Plate;
    let sc = still(true);
    let mut plate = Plate::new(&sc.plate, &sc.blanket, &mut Noise::new(1, 2));
    let n = plate.normal();
    let x = plate.truth.r.column(0).into_owned();
    let p0 = plate.truth.p + n * (sc.blanket.thickness_m - 4e-4);
    let v0 = nalgebra::Vector3::zeros();
    let c0 = plate.contact(&p0, &v0);
    assert!(c0.in_contact && c0.tangential_n < 1e-12);
    // 0.05 mm sideways: the stick spring pushes back without slipping.
    let c1 = plate.contact(&(p0 + x * 5e-5), &v0);
    assert!(!c1.slipping);
    let ft = c1.force - n * n.dot(&c1.force);
    assert!(ft.dot(&x) < 0.0 && ft.norm() < 0.5 * c1.normal_n + 1.0);
    // Back to the start: the force returns to zero (no drift of the anchor while sticking).
    let c2 = plate.contact(&p0, &v0);
    assert!(c2.tangential_n < 1e-9);
    // A long push slides; reversing the direction reverses the force at once after re-sticking.
    let c3 = plate.contact(&(p0 + x * 5e-3), &v0);
    assert!(c3.slipping);
    let c4 = plate.contact(&(p0 + x * 4.9e-3), &v0);
    let f4 = c4.force - n * n.dot(&c4.force);
    assert!(
        f4.dot(&x) < 0.0,
        "still resisting the original direction while unloading"
    );
    let c5 = plate.contact(&(p0 + x * 4.0e-3), &v0);
    let f5 = c5.force - n * n.dot(&c5.force);
    assert!(
        f5.dot(&x) > 0.0,
        "moving back: friction now opposes the new motion"
    );
    assert!(c5.slipping);
}

#[test]
fn each_servo_is_stable_and_tracks_a_ramp() {
    let sc = still(true);
    // Well clear of the plate: nearly straight up.
    let q0 = [0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0];
    for j in 0..N_JOINTS {
        let mut sim = Sim::new(&sc).unwrap();
        sim.reset_joints(&q0);
        let rate = 0.1; // rad/s
        let mut max_late_err: f64 = 0.0;
        for k in 1..=1500 {
            let t = k as f64 * 1e-3;
            let mut cmd = JointCommand {
                q: q0,
                qd: [0.0; N_JOINTS],
            };
            cmd.q[j] = q0[j] + rate * t;
            cmd.qd[j] = rate;
            sim.step(&cmd).unwrap();
            assert!(!sim.truth().in_contact);
            if k > 700 {
                max_late_err = max_late_err.max((sim.truth().q[j] - cmd.q[j]).abs());
            }
        }
        assert!(max_late_err < 2e-3, "joint {j}: ramp error {max_late_err}");
        // Stability: a step of 0.02 rad decays, with bounded overshoot.
        let mut sim = Sim::new(&sc).unwrap();
        sim.reset_joints(&q0);
        let mut cmd = JointCommand {
            q: q0,
            qd: [0.0; N_JOINTS],
        };
        cmd.q[j] += 0.02;
        let mut peak: f64 = 0.0;
        for _ in 0..2000 {
            sim.step(&cmd).unwrap();
            peak = peak.max(sim.truth().q[j] - q0[j]);
        }
        let err = (sim.truth().q[j] - cmd.q[j]).abs();
        assert!(err < 3e-4, "joint {j}: step not settled, err {err}");
        assert!(peak < 0.02 * 1.2, "joint {j}: overshoot {peak}");
        assert!(sim.truth().qd[j].abs() < 1e-3, "joint {j}: still moving");
    }
}

#[test]
fn commands_outside_limits_or_not_finite_are_rejected_and_not_integrated() {
    let sc = still(true);
    let mut sim = Sim::new(&sc).unwrap();
    let hold = *sim.command();
    sim.step(&hold).unwrap();
    let before = sim.truth();
    let steps = sim.steps();
    let limits = sim.nominal_model().limits;
    let mut bad = Vec::new();
    let mut c = hold;
    c.q[2] = f64::NAN;
    bad.push((c, SimError::NonFinite { joint: 2 }));
    let mut c = hold;
    c.qd[6] = f64::INFINITY;
    bad.push((c, SimError::NonFinite { joint: 6 }));
    let mut c = hold;
    c.q[3] = limits[3].max + 0.01;
    bad.push((
        c,
        SimError::PositionOutOfRange {
            joint: 3,
            value: limits[3].max + 0.01,
        },
    ));
    let mut c = hold;
    c.qd[0] = -6.0;
    bad.push((
        c,
        SimError::VelocityOutOfRange {
            joint: 0,
            value: -6.0,
        },
    ));
    for (c, want) in bad {
        let e = sim.step(&c).unwrap_err();
        match (e, want) {
            (SimError::NonFinite { joint: a }, SimError::NonFinite { joint: b }) => {
                assert_eq!(a, b)
            }
            _ => assert_eq!(e, want),
        }
        assert!(!e.to_string().is_empty());
        assert_eq!(
            sim.steps(),
            steps,
            "a refused command must not advance time"
        );
        assert_eq!(
            sim.truth(),
            before,
            "a refused command must not change the state"
        );
        assert_eq!(sim.command(), &hold, "the last good command stays");
    }
}

#[test]
fn joint_limits_and_torque_limits_are_enforced() {
    let sc = still(true);
    let mut sim = Sim::new(&sc).unwrap();
    let lim = sim.nominal_model().limits;
    // Drive joint 7 at its upper limit with a large feed-forward speed: it must stop there.
    let mut cmd = *sim.command();
    cmd.q[6] = lim[6].max;
    cmd.qd[6] = 5.0;
    let mut hit = false;
    let mut sat = false;
    let mut max_dqd: f64 = 0.0;
    let mut last_qd = sim.truth().qd[6];
    for _ in 0..4000 {
        sim.step(&cmd).unwrap();
        let tr = sim.truth();
        assert!(tr.q[6] <= lim[6].max && tr.q[6] >= lim[6].min);
        hit |= tr.at_limit[6];
        sat |= tr.torque_saturated[6];
        if !tr.at_limit[6] {
            max_dqd = max_dqd.max((tr.qd[6] - last_qd).abs());
        }
        last_qd = tr.qd[6];
    }
    assert!(hit, "the hard stop was never reached");
    assert!(sat, "the torque should saturate on such a command");
    // Acceleration bounded by tau_max / I (5 N m / 0.0015 kg m^2) plus viscous terms.
    let bound = 5.0 / 0.0015 * 1e-3 * 1.05;
    assert!(
        max_dqd <= bound,
        "velocity jumped {max_dqd} > {bound} rad/s per tick"
    );
}

#[test]
fn sensor_gravity_term_turns_with_the_orientation() {
    let sc = still(true);
    let mut sim = Sim::new(&sc).unwrap();
    let scaling = *sim.scaling();
    let q0 = *sim.start_q();
    let m = 0.145;
    let g = 9.80665;
    let lsb = scaling.lsb(2);
    let mut seen = Vec::new();
    for dq6 in [0.0, 0.5, 1.0] {
        let mut q = q0;
        q[5] += dq6;
        sim.reset_joints(&q);
        let hold = *sim.command();
        for _ in 0..20 {
            sim.step(&hold).unwrap();
        }
        assert!(!sim.truth().in_contact);
        let w = scaling.counts_to_wrench(&sim.ft_raw().counts);
        // Independent check: gravity (0, 0, -m g) in the sensor frame from the truth FK.
        let rs = sim.truth_model().fk_frames(&q).sensor.r;
        let f = rs.transpose() * nalgebra::Vector3::new(0.0, 0.0, -m * g);
        let mo = nalgebra::Vector3::new(0.0, 0.0, 0.03).cross(&f);
        for k in 0..3 {
            assert!(
                (w[k] - f[k]).abs() <= lsb * 1.01 + 1e-12,
                "force {k}: {} vs {}",
                w[k],
                f[k]
            );
            assert!(
                (w[k + 3] - mo[k]).abs() <= scaling.lsb(3) * 1.01,
                "moment {k}"
            );
        }
        seen.push(f);
    }
    // It turned: the readings differ by the rotation, with the same magnitude.
    assert!((seen[0] - seen[2]).norm() > 0.5);
    for f in &seen {
        assert!((f.norm() - m * g).abs() < 1e-9);
    }
}

#[test]
fn counts_are_quantized_saturate_and_use_a_left_handed_raw_frame() {
    let s = sim::Jr3Scaling::jr3_default();
    let (c, sat) = s.wrench_to_counts(&[10.0, -250.0, 20.0, 1.0, 6.0, 1.0]);
    // Left-handed raw frame: z reflected, so Fz, Mx, My flip and Mz does not.
    assert!(c[3] < 0 && c[5] > 0);
    assert_eq!(c[0], (10.0f64 / 100.0 * 16384.0).round() as i16);
    assert!(sat[1] && c[1] == -16384);
    assert_eq!(
        c[2],
        -((20.0f64 / 200.0 * 16384.0).round() as i16),
        "Fz is flipped"
    );
    assert!(sat[4] && !sat[0] && !sat[2]);
    let w = s.counts_to_wrench(&c);
    assert!((w[0] - 10.0).abs() <= s.lsb(0) / 2.0);
    assert!((w[2] - 20.0).abs() <= s.lsb(2) / 2.0);
    assert!((w[5] - 1.0).abs() <= s.lsb(5) / 2.0);
    assert!((w[3] - 1.0).abs() <= s.lsb(3) / 2.0);
    let (c, _) = s.wrench_to_counts(&[f64::NAN; 6]);
    assert_eq!(c, [0; 6]);
}

#[test]
fn encoders_are_quantized() {
    let sc = still(true);
    let mut sim = Sim::new(&sc).unwrap();
    let cmd = *sim.command();
    assert_eq!(sim.joint_state().seq, 0);
    sim.step(&cmd).unwrap();
    sim.step(&cmd).unwrap();
    assert_eq!(sim.joint_state().seq, 2, "one reading per tick");
    for i in 0..N_JOINTS {
        let step = 2.0 * std::f64::consts::PI / sc.arm.encoder_counts_per_rev[i];
        let counts = sim.joint_state().q[i] / step;
        assert!((counts - counts.round()).abs() < 1e-6);
        assert!((sim.joint_state().q[i] - sim.truth().q[i]).abs() <= step / 2.0 + 1e-12);
    }
}

#[test]
fn dig_in_is_detected_and_the_plate_stops_the_tool() {
    let text = scenario_text("[[operator.segment]]\nduration_s = 100.0\n", true)
        + "\n[blanket]\nthickness_m = 0.001\n\n[force]\nmean_n = 25.0\n";
    let sc = parse(&text);
    let mut sim = Sim::new(&sc).unwrap();
    let mut drv = ReferenceDriver::new(&sc, &sim);
    drive(&mut sim, &mut drv, 4000);
    let tr = sim.truth();
    assert!(tr.dig_in, "k h = 12.4 N < 25 N must dig in");
    // The plate is very stiff: far less than a millimetre past the blanket.
    assert!(tr.penetration_m - 0.001 < 1e-4, "{}", tr.penetration_m);
    // Force control against the stiff plate chatters, but the force stays bounded.
    let mut fmax: f64 = 0.0;
    for _ in 0..1000 {
        drive(&mut sim, &mut drv, 1);
        let tr = sim.truth();
        fmax = fmax.max(tr.normal_force_n);
        assert!(tr.penetration_m < 0.0012, "{}", tr.penetration_m);
    }
    assert!(fmax > 20.0 && fmax < 80.0, "{fmax}");
}

#[test]
fn stiffness_field_has_the_requested_mean_spread_and_stiffer_seams() {
    use sim::noise::Noise;
    use sim::plate::StiffnessField;
    let mut sc = still(true);
    sc.blanket.variation = 0.22;
    let f = StiffnessField::new(&sc.plate, &sc.blanket, &mut Noise::new(9, 2));
    let (mut s, mut s2, mut n) = (0.0, 0.0, 0.0);
    for i in 0..200 {
        for j in 0..200 {
            let k = f.at(-0.3 + 0.003 * i as f64, -0.3 + 0.003 * j as f64);
            s += k;
            s2 += k * k;
            n += 1.0;
        }
    }
    let mean = s / n;
    let std = (s2 / n - mean * mean).sqrt();
    assert!((mean / 12_400.0 - 1.0).abs() < 0.06, "mean {mean}");
    assert!(
        (std / mean - 0.22).abs() < 0.06,
        "relative std {}",
        std / mean
    );
    let mut sc2 = sc.clone();
    sc2.blanket.variation = 0.0;
    sc2.blanket.seam.push(sim::scenario::SeamSpec {
        along: "x".into(),
        position_m: 0.05,
        width_m: 0.02,
        stiffness_factor: 1.5,
    });
    let f2 = StiffnessField::new(&sc2.plate, &sc2.blanket, &mut Noise::new(9, 2));
    assert!((f2.at(0.1, 0.05) - 18_600.0).abs() < 1.0);
    assert!((f2.at(0.1, 0.0) - 12_400.0).abs() < 1.0);
}

#[test]
fn misalignment_truth_follows_the_sign_convention() {
    // A plate turned by +a about y_c: a cutter aligned with the nominal plate sees alpha = +a,
    // and the tip moving along x_c under force control follows v_c = Ry(a) x_c.
    let text = scenario_text(
        "[[operator.segment]]\nduration_s = 6.0\nvx_mps = 0.02\n",
        true,
    )
    .replace(
        "cut_heading_deg = 90.0",
        "cut_heading_deg = 90.0\nmisalignment_y_deg = 8.0",
    );
    let sc = parse(&text);
    let mut sim = Sim::new(&sc).unwrap();
    assert!(
        (sim.truth().alpha_deg - 8.0).abs() < 1e-6,
        "{}",
        sim.truth().alpha_deg
    );
    let mut drv = ReferenceDriver::new(&sc, &sim);
    drive(&mut sim, &mut drv, 2000);
    let p0 = sim.truth().tip.p;
    drive(&mut sim, &mut drv, 5000);
    let tr = sim.truth();
    let d = tr.tip.p - p0;
    let (xc, zc) = (tr.tip.r.column(0), tr.tip.r.column(2));
    let alpha = (-(d.dot(&zc))).atan2(d.dot(&xc)).to_degrees();
    assert!((alpha - 8.0).abs() < 0.3, "path angle {alpha}");
    // A positive rotation of the cutter about its own y_c reduces alpha.
    let r = tr.tip.r * rot_y(1f64.to_radians());
    let da = sim.plate().alpha_deg(&r) - tr.alpha_deg;
    assert!((da + 1.0).abs() < 1e-3, "{da}");
    let _ = rot_x(0.0);
}

#[test]
fn sensor_has_bias_white_noise_and_slow_drift() {
    let sc = still(false);
    let mut sim = Sim::new(&sc).unwrap();
    // Lift the tool well clear of the blanket.
    let mut q = *sim.start_q();
    q[3] -= 0.3;
    sim.reset_joints(&q);
    let hold = *sim.command();
    let scaling = *sim.scaling();
    let mean_over = |sim: &mut Sim, n: usize| {
        let (mut s, mut s2) = ([0.0f64; 6], [0.0f64; 6]);
        for _ in 0..n {
            sim.step(&hold).unwrap();
            assert!(!sim.truth().in_contact);
            let w = scaling.counts_to_wrench(&sim.ft_raw().counts);
            for k in 0..6 {
                s[k] += w[k];
                s2[k] += w[k] * w[k];
            }
        }
        let n = n as f64;
        let mut m = [0.0; 6];
        let mut sd = [0.0; 6];
        for k in 0..6 {
            m[k] = s[k] / n;
            sd[k] = (s2[k] / n - m[k] * m[k]).max(0.0).sqrt();
        }
        (m, sd)
    };
    sim.step(&hold).unwrap();
    let rs = sim.truth_model().fk_frames(&sim.truth().q).sensor.r;
    let g = sim.tool_mass().gravity_wrench(&rs);
    let (m0, sd0) = mean_over(&mut sim, 2000);
    for k in 0..3 {
        // Bias as configured (plus a little drift), noise about 0.02 N through the low-pass.
        let b = m0[k] - g[k];
        assert!((b - sc.sensor.bias[k]).abs() < 0.2, "bias {k}: {b}");
        assert!(sd0[k] > 0.012 && sd0[k] < 0.03, "noise {k}: {}", sd0[k]);
    }
    // Two minutes later the offset has drifted, slowly and boundedly.
    for _ in 0..120 {
        mean_over(&mut sim, 1000);
    }
    let (m1, _) = mean_over(&mut sim, 2000);
    let moved: f64 = (0..3).map(|k| (m1[k] - m0[k]).abs()).sum();
    assert!(moved > 0.005 && moved < 0.6, "drift over 2 min: {moved}");
}

#[test]
fn transmission_compliance_hides_link_deflection_from_the_encoders() {
    let mut gaps = Vec::new();
    for kt in [0.0, 300.0] {
        let mut sc = still(true);
        sc.arm.transmission_stiffness = [kt; N_JOINTS];
        let mut sim = Sim::new(&sc).unwrap();
        let mut drv = ReferenceDriver::new(&sc, &sim);
        drive(&mut sim, &mut drv, 4000);
        let tr = sim.truth();
        assert!(tr.in_contact && (tr.normal_force_n - 5.0).abs() < 0.5);
        let seen = sim.nominal_model().fk(&sim.joint_state().q);
        gaps.push((seen.p - tr.tip.p).norm());
    }
    // Rigid: only encoder quantization separates the two (no calibration error here).
    assert!(gaps[0] < 5e-5, "rigid gap {}", gaps[0]);
    // Compliant cables: the encoders miss a deflection under the 5 N load.
    assert!(
        gaps[1] > 4.0 * gaps[0] && gaps[1] > 2e-4,
        "compliant gap {gaps:?}"
    );
}

#[test]
fn operator_is_uneven_within_its_limits_and_stops_when_told() {
    use sim::driver::OperatorModel;
    let sc = parse(&scenario_text(
        "speed_jitter = 0.5\nwander_mps = 0.002\n[[operator.segment]]\nduration_s = 5.0\nvx_mps = 0.04\n[[operator.segment]]\nduration_s = 2.0\n[[operator.segment]]\nduration_s = 3.0\nvx_mps = 0.02\nyaw_rate_deg_s = 10.0\n",
        true,
    ));
    let mut op = OperatorModel::new(&sc);
    let mut op2 = OperatorModel::new(&sc);
    let (mut vmin, mut vmax, mut lat): (f64, f64, f64) = (1.0, 0.0, 0.0);
    for k in 0..12_000 {
        let t = k as f64 * 1e-3;
        let (v, yaw) = op.update(t);
        assert_eq!((v, yaw), op2.update(t), "deterministic");
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        assert!(speed <= 0.042 + 1e-12, "over the speed limit: {speed}");
        if t < 1.0 {
            assert_eq!(speed, 0.0, "no motion before start_s");
        }
        if (2.5..5.5).contains(&t) {
            vmin = vmin.min(v[0]);
            vmax = vmax.max(v[0]);
            lat = lat.max(v[1].abs());
        }
        if (6.8..8.0).contains(&t) {
            assert!(speed < 1e-12 && yaw == 0.0, "the stop holds still at {t}");
        }
        if (8.5..11.0).contains(&t) {
            assert!((yaw - 10f64.to_radians()).abs() < 1e-12);
        }
    }
    assert!(vmax - vmin > 0.005, "speed should vary: {vmin} .. {vmax}");
    assert!(lat > 2e-4, "lateral wander expected: {lat}");
}
