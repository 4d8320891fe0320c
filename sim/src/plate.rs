//! The plate and its MLI blanket: true and nominal plate frames, the stiffness field k(x, y)
//! with seams, and the contact model (normal spring-damper, stiff wall past the blanket,
//! elasto-plastic friction `mu F_n + F_c` with stick and slip). Optional MLI effects, each off
//! by default: thickness variation (a wavy top surface over the flat plate), nonlinear
//! stiffening under compression, a viscoelastic (Maxwell) branch giving hysteresis, and the
//! cutting process's normal-force ripple.

use crate::kinematics::{Pose, rot_x, rot_y, rot_z};
use crate::noise::Noise;
use crate::scenario::{BlanketSpec, PlateSpec};
use nalgebra::{Matrix3, Vector3};

/// A precomputed stiffness field on a regular grid in true plate coordinates.
#[derive(Debug, Clone)]
pub struct StiffnessField {
    k: Vec<f32>,
    nx: usize,
    ny: usize,
    x0: f64,
    y0: f64,
    inv_h: f64,
    mean: f64,
}

impl StiffnessField {
    /// Build the field: mean stiffness, a smooth random part (sum of random cosines, relative
    /// std `variation`, correlation length `corr`), stiffer seam strips.
    pub fn new(plate: &PlateSpec, b: &BlanketSpec, rng: &mut Noise) -> Self {
        const MODES: usize = 32;
        let mut modes = [(0.0f64, 0.0f64, 0.0f64); MODES];
        for m in modes.iter_mut() {
            // Gaussian spectrum: wave vector ~ N(0, 1/corr^2) per component.
            let kx = rng.gauss() / b.correlation_length_m;
            let ky = rng.gauss() / b.correlation_length_m;
            let ph = rng.uniform() * 2.0 * core::f64::consts::PI;
            *m = (kx, ky, ph);
        }
        let amp = (2.0 / MODES as f64).sqrt();
        let h = b.grid_m;
        let nx = (plate.size_m[0] / h).ceil() as usize + 1;
        let ny = (plate.size_m[1] / h).ceil() as usize + 1;
        let x0 = -0.5 * plate.size_m[0];
        let y0 = -0.5 * plate.size_m[1];
        // Separable evaluation: cos(kx x + ky y + ph) = cx(x) cy(y) - sx(x) sy(y).
        let mut cx = vec![0.0f64; MODES * nx];
        let mut sx = vec![0.0f64; MODES * nx];
        let mut cy = vec![0.0f64; MODES * ny];
        let mut sy = vec![0.0f64; MODES * ny];
        for (m, &(kx, ky, ph)) in modes.iter().enumerate() {
            for i in 0..nx {
                let (s, c) = (kx * (x0 + i as f64 * h)).sin_cos();
                cx[m * nx + i] = c;
                sx[m * nx + i] = s;
            }
            for j in 0..ny {
                let (s, c) = (ky * (y0 + j as f64 * h) + ph).sin_cos();
                cy[m * ny + j] = c;
                sy[m * ny + j] = s;
            }
        }
        let mut k = Vec::with_capacity(nx * ny);
        let mut g = vec![0.0f64; nx];
        for j in 0..ny {
            let y = y0 + j as f64 * h;
            g.iter_mut().for_each(|v| *v = 0.0);
            for m in 0..MODES {
                let (c2, s2) = (cy[m * ny + j], sy[m * ny + j]);
                let cxm = &cx[m * nx..(m + 1) * nx];
                let sxm = &sx[m * nx..(m + 1) * nx];
                for ((gv, c1), s1) in g.iter_mut().zip(cxm).zip(sxm) {
                    *gv += c1 * c2 - s1 * s2;
                }
            }
            for (i, gv) in g.iter().enumerate() {
                let x = x0 + i as f64 * h;
                let mut val = b.stiffness_n_per_m * (1.0 + b.variation * amp * gv);
                for s in &b.seam {
                    let d = if s.along == "x" {
                        y - s.position_m
                    } else {
                        x - s.position_m
                    };
                    val *= 1.0 + (s.stiffness_factor - 1.0) * seam_bump(d, s.width_m);
                }
                let val = val.max(0.3 * b.stiffness_n_per_m);
                k.push(val as f32);
            }
        }
        Self {
            k,
            nx,
            ny,
            x0,
            y0,
            inv_h: 1.0 / h,
            mean: b.stiffness_n_per_m,
        }
    }

    /// Stiffness at plate coordinates (x, y) (bilinear; clamped at the edges).
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let fx = ((x - self.x0) * self.inv_h).clamp(0.0, (self.nx - 1) as f64 - 1e-9);
        let fy = ((y - self.y0) * self.inv_h).clamp(0.0, (self.ny - 1) as f64 - 1e-9);
        if !(fx.is_finite() && fy.is_finite()) {
            return self.mean;
        }
        let i = fx as usize;
        let j = fy as usize;
        let tx = fx - i as f64;
        let ty = fy - j as f64;
        let base = j * self.nx + i;
        let (Some(&a), Some(&b2), Some(&c), Some(&d)) = (
            self.k.get(base),
            self.k.get(base + 1),
            self.k.get(base + self.nx),
            self.k.get(base + self.nx + 1),
        ) else {
            return self.mean;
        };
        let top = f64::from(a) + (f64::from(b2) - f64::from(a)) * tx;
        let bot = f64::from(c) + (f64::from(d) - f64::from(c)) * tx;
        top + (bot - top) * ty
    }

    /// Nominal mean stiffness (N/m).
    pub fn mean(&self) -> f64 {
        self.mean
    }
}

/// Flat-topped strip profile: 1 inside, cosine edges 2 mm wide (or a quarter of the width).
fn seam_bump(d: f64, width: f64) -> f64 {
    let half = 0.5 * width;
    let edge = (0.25 * width).min(0.002);
    let a = d.abs();
    if a <= half - edge {
        1.0
    } else if a >= half + edge {
        0.0
    } else {
        0.5 * (1.0 + (core::f64::consts::PI * (a - (half - edge)) / (2.0 * edge)).cos())
    }
}

/// The blanket's thickness variation: a sum of cosines with wave vectors of random direction
/// and a length near the dominant wavelength (0.7 to 1.3 of it), scaled to the requested std.
#[derive(Debug, Clone)]
pub struct Waviness {
    modes: Vec<(f64, f64, f64)>,
    amp: f64,
}

impl Waviness {
    /// Modes in the waviness sum.
    pub const MODES: usize = 8;

    /// The field of std `std_m` and dominant wavelength `wavelength_m`; none when `std_m` is 0
    /// (no random draws, so scenarios without it are unchanged).
    pub fn new(std_m: f64, wavelength_m: f64, rng: &mut Noise) -> Option<Self> {
        if std_m <= 0.0 {
            return None;
        }
        let modes = (0..Self::MODES)
            .map(|_| {
                let th = rng.uniform() * 2.0 * core::f64::consts::PI;
                let kk = 2.0 * core::f64::consts::PI / wavelength_m * (0.7 + 0.6 * rng.uniform());
                let ph = rng.uniform() * 2.0 * core::f64::consts::PI;
                (kk * th.cos(), kk * th.sin(), ph)
            })
            .collect();
        Some(Self {
            modes,
            amp: std_m * (2.0 / Self::MODES as f64).sqrt(),
        })
    }

    /// The thickness offset at plate coordinates (x, y) (m).
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> f64 {
        self.amp
            * self
                .modes
                .iter()
                .map(|&(kx, ky, ph)| (kx * x + ky * y + ph).cos())
                .sum::<f64>()
    }
}

/// Result of one contact evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactResult {
    /// Contact force on the tool (base frame, N).
    pub force: Vector3<f64>,
    /// Normal force magnitude (N, >= 0).
    pub normal_n: f64,
    /// Tangential (friction) force magnitude (N).
    pub tangential_n: f64,
    /// Penetration into the blanket surface (m; negative: above it).
    pub penetration_m: f64,
    /// Local stiffness (N/m).
    pub k_local: f64,
    /// Tip is touching the blanket.
    pub in_contact: bool,
    /// Tip went through the blanket to the plate.
    pub dig_in: bool,
    /// Friction is sliding (not sticking).
    pub slipping: bool,
}

/// Plate, blanket and contact state.
#[derive(Debug, Clone)]
pub struct Plate {
    /// Nominal (registered) plate frame: z the nominal normal, x the nominal cut heading.
    pub nominal: Pose,
    /// True plate frame (surface under the blanket).
    pub truth: Pose,
    field: StiffnessField,
    thickness: f64,
    damping: f64,
    wall: f64,
    mu: f64,
    fc: f64,
    kt: f64,
    ct: f64,
    anchor: Vector3<f64>,
    anchored: bool,
    waviness: Option<Waviness>,
    stiffening: f64,
    ve_k: f64,
    ve_tau: f64,
    ve_force: f64,
    ripple_std: f64,
    ripple_tau: f64,
    ripple: f64,
    ripple_rng: Option<Noise>,
    dt: f64,
}

impl Plate {
    /// Build from the scenario.
    pub fn new(p: &PlateSpec, b: &BlanketSpec, rng: &mut Noise) -> Self {
        let r0: Matrix3<f64> = rot_z(p.cut_heading_deg.to_radians());
        let o = Vector3::new(p.origin_m[0], p.origin_m[1], p.origin_m[2]);
        let nominal = Pose { r: r0, p: o };
        let rt = r0
            * rot_y(p.misalignment_y_deg.to_radians())
            * rot_x(p.misalignment_x_deg.to_radians());
        let truth = Pose {
            r: rt,
            p: o + r0.column(2) * p.offset_m,
        };
        let field = StiffnessField::new(p, b, rng);
        // The optional effects draw from the field's stream only when enabled, after the
        // stiffness field: scenarios without them see the same random numbers as before.
        let waviness = Waviness::new(b.thickness_variation_m, b.waviness_wavelength_m, rng);
        let ripple_rng = (b.cutting_ripple_n > 0.0)
            .then(|| Noise::new((rng.uniform() * 9.007_199_254_740_992e15) as u64, 11));
        Self {
            waviness,
            stiffening: b.stiffening_m,
            ve_k: b.viscoelastic_stiffness_n_per_m,
            ve_tau: b.viscoelastic_tau_s,
            ve_force: 0.0,
            ripple_std: b.cutting_ripple_n,
            ripple_tau: b.cutting_ripple_tau_s,
            ripple: 0.0,
            ripple_rng,
            dt: 0.0,
            nominal,
            truth,
            field,
            thickness: b.thickness_m,
            damping: b.damping_n_s_per_m,
            wall: b.wall_stiffness_n_per_m,
            mu: b.friction_mu,
            fc: b.friction_fc_n,
            kt: b.stick_stiffness_n_per_m,
            ct: b.stick_damping_n_s_per_m,
            anchor: Vector3::zeros(),
            anchored: false,
        }
    }

    /// Blanket thickness (m).
    pub fn thickness(&self) -> f64 {
        self.thickness
    }

    /// True plate normal (base frame).
    pub fn normal(&self) -> Vector3<f64> {
        self.truth.r.column(2).into_owned()
    }

    /// The stiffness field.
    pub fn field(&self) -> &StiffnessField {
        &self.field
    }

    /// The thickness variation at true plate coordinates (x, y) (m; 0 without waviness).
    pub fn thickness_offset(&self, x: f64, y: f64) -> f64 {
        self.waviness.as_ref().map_or(0.0, |w| w.at(x, y))
    }

    /// Sets the time step between contact evaluations (s), which the stateful effects
    /// (viscoelastic branch, cutting ripple) integrate over; 0 (the default) freezes them.
    pub fn set_step(&mut self, dt_s: f64) {
        self.dt = dt_s.max(0.0);
    }

    /// Contact force for a tip at `p` moving with `v` (base frame); updates the friction anchor.
    #[inline]
    pub fn contact(&mut self, p: &Vector3<f64>, v: &Vector3<f64>) -> ContactResult {
        let n = self.truth.r.column(2).into_owned();
        let rel = p - self.truth.p;
        let height = n.dot(&rel);
        let lx = self.truth.r.column(0).dot(&rel);
        let ly = self.truth.r.column(1).dot(&rel);
        let thickness = self.thickness + self.thickness_offset(lx, ly);
        let pen = thickness - height;
        if pen <= 0.0 {
            self.anchored = false;
            self.ve_force = 0.0;
            return ContactResult {
                penetration_m: pen,
                k_local: 0.0,
                ..ContactResult::default()
            };
        }
        let k = self.field.at(lx, ly);
        let pen_rate = -n.dot(v);
        let dig_in = pen > thickness;
        let d = pen.min(thickness);
        let mut fnorm = k * d;
        if self.stiffening > 0.0 {
            fnorm *= 1.0 + d / self.stiffening;
        }
        if dig_in {
            fnorm += self.wall * (pen - thickness);
        }
        fnorm += self.damping * pen_rate;
        if self.ve_k > 0.0 && self.dt > 0.0 {
            // Maxwell branch: dF/dt = k_v d' - F / tau (exact decay over the step).
            let decay = (-self.dt / self.ve_tau).exp();
            self.ve_force = self.ve_force * decay + self.ve_k * pen_rate * self.dt;
            fnorm += self.ve_force;
        }
        if let Some(rng) = self.ripple_rng.as_mut()
            && self.dt > 0.0
        {
            // Ornstein-Uhlenbeck process of std ripple_std and correlation time ripple_tau.
            let a = (-self.dt / self.ripple_tau).exp();
            self.ripple = a * self.ripple + self.ripple_std * (1.0 - a * a).sqrt() * rng.gauss();
            let vt = (v - n * n.dot(v)).norm();
            fnorm += self.ripple * (vt / 0.005).min(1.0);
        }
        let fnorm = fnorm.max(0.0);
        // Elasto-plastic friction: a tangential spring to an anchor that slides when the spring
        // force exceeds mu F_n + F_c (F_c fades in over the first newton of normal force).
        let fmax = self.mu * fnorm + self.fc * (fnorm / 1.0).min(1.0);
        if !self.anchored {
            self.anchor = *p;
            self.anchored = true;
        }
        let mut e = p - self.anchor;
        e -= n * n.dot(&e);
        let mut fs = -self.kt * e;
        let fs_mag = fs.norm();
        let mut slipping = false;
        if fs_mag > fmax {
            slipping = true;
            fs *= fmax / fs_mag;
            // Slide the anchor so that the spring carries exactly fmax.
            self.anchor = p + fs / self.kt;
        }
        let vt = v - n * n.dot(v);
        let (ft, ft_mag) = if slipping {
            (fs, fmax)
        } else {
            let f = fs - self.ct * vt;
            let m = f.norm();
            if m > fmax {
                (f * (fmax / m), fmax)
            } else {
                (f, m)
            }
        };
        ContactResult {
            force: n * fnorm + ft,
            normal_n: fnorm,
            tangential_n: ft_mag,
            penetration_m: pen,
            k_local: k,
            in_contact: true,
            dig_in,
            slipping,
        }
    }

    /// Signed misalignment angle alpha (deg) of a cutter with rotation `r` (cutter to base):
    /// the angle about y_c from x_c to the projection of x_c onto the true plate.
    pub fn alpha_deg(&self, r: &Matrix3<f64>) -> f64 {
        let n = self.normal();
        let xc = r.column(0).into_owned();
        let zc = r.column(2).into_owned();
        let v = xc - n * n.dot(&xc);
        (-(v.dot(&zc))).atan2(v.dot(&xc)).to_degrees()
    }

    /// Signed angle (deg) about x_c from y_c to the projection of y_c onto the true plate
    /// (the second misalignment component, visible once the cut turns).
    pub fn beta_deg(&self, r: &Matrix3<f64>) -> f64 {
        let n = self.normal();
        let yc = r.column(1).into_owned();
        let zc = r.column(2).into_owned();
        let v = yc - n * n.dot(&yc);
        (v.dot(&zc)).atan2(v.dot(&yc)).to_degrees()
    }
}
