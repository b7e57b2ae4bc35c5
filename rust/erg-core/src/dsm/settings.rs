use crate::error::{ErgError, Result};

/// Gain and absolute safety margin of one constraint class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassGains {
    /// `κ_c > 0`: converts the margin (constraint unit) into a reference speed.
    pub kappa: f64,
    /// `δ_c ≥ 0`: the margin kept from the boundary (constraint unit).
    pub delta: f64,
}

/// The terminal energy threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EnergyMax {
    /// A fixed `E_max` (J).
    Fixed(f64),
    /// The Lyapunov threshold of [`energy_threshold`](super::energy_threshold).
    Auto,
}

/// Where distances are checked along the prediction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Every sample, every pair: the definition.
    Exact,
    /// Every `stride`-th sample (and the last); in between, each distance is bounded
    /// from below by its last checked value minus a bound on how far any robot point
    /// can have moved since. Never above the exact margin.
    Fast {
        /// Samples between distance checks, ≥ 1.
        stride: usize,
    },
}

/// Everything the dynamic safety margin needs besides the model and the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct DsmSettings {
    /// Proportional gains `K_P` (N·m/rad), dimension `nq`.
    pub kp: Vec<f64>,
    /// Derivative gains `K_D` (N·m·s/rad), dimension `nq`.
    pub kd: Vec<f64>,
    /// Prediction horizon `T` (s).
    pub horizon: f64,
    /// Prediction step `dt` (s).
    pub dt: f64,
    /// Exact or fast distance checking.
    pub mode: Mode,
    /// Torque class (N·m).
    pub torque: ClassGains,
    /// Joint-position class (rad).
    pub joint_position: ClassGains,
    /// Joint-speed class (rad/s).
    pub joint_speed: ClassGains,
    /// End-effector linear-speed class (m/s).
    pub ee_linear: ClassGains,
    /// End-effector angular-speed class (rad/s).
    pub ee_angular: ClassGains,
    /// End-effector linear speed limit (m/s).
    pub v_max: f64,
    /// End-effector angular speed limit (rad/s).
    pub omega_max: f64,
    /// Obstacle class (m).
    pub obstacles: ClassGains,
    /// Human class (m).
    pub humans: ClassGains,
    /// Bound on how fast people approach (m/s), added to every human shape's speed.
    pub human_speed: f64,
    /// Self-collision class (m).
    pub self_collision: ClassGains,
    /// Terminal-energy gain `κ_E` (1/(J·s)).
    pub terminal_kappa: f64,
    /// The terminal energy threshold.
    pub energy_max: EnergyMax,
}

fn positive(what: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ErgError::Invalid(format!("{what} must be finite and > 0, got {v}")))
    }
}

fn non_negative(what: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ErgError::Invalid(format!("{what} must be finite and >= 0, got {v}")))
    }
}

impl DsmSettings {
    /// Number of prediction steps `N = round(T / dt)`.
    pub fn steps(&self) -> usize {
        (self.horizon / self.dt).round() as usize
    }

    /// Checks every value, with a message naming the bad one.
    pub fn validate(&self, nq: usize) -> Result<()> {
        for (what, g) in [("kp", &self.kp), ("kd", &self.kd)] {
            if g.len() != nq {
                return Err(ErgError::Invalid(format!("gains {what} has {} entries, the robot has {nq} joints", g.len())));
            }
            for &v in g.iter() {
                positive(what, v)?;
            }
        }
        positive("prediction horizon", self.horizon)?;
        positive("prediction dt", self.dt)?;
        if self.dt > self.horizon {
            return Err(ErgError::Invalid("prediction dt must not exceed the horizon".into()));
        }
        if self.steps() > 1_000_000 {
            return Err(ErgError::Invalid("prediction has more than 1e6 steps".into()));
        }
        if let Mode::Fast { stride } = self.mode {
            if stride == 0 {
                return Err(ErgError::Invalid("distance_stride must be >= 1".into()));
            }
        }
        for (what, c) in [
            ("torque", self.torque),
            ("joint_position", self.joint_position),
            ("joint_speed", self.joint_speed),
            ("ee_speed linear", self.ee_linear),
            ("ee_speed angular", self.ee_angular),
            ("obstacles", self.obstacles),
            ("humans", self.humans),
            ("self_collision", self.self_collision),
        ] {
            positive(&format!("{what} kappa"), c.kappa)?;
            non_negative(&format!("{what} delta"), c.delta)?;
        }
        positive("ee_speed v_max", self.v_max)?;
        positive("ee_speed omega_max", self.omega_max)?;
        non_negative("humans approach_speed", self.human_speed)?;
        positive("terminal kappa", self.terminal_kappa)?;
        if let EnergyMax::Fixed(e) = self.energy_max {
            positive("terminal energy_max", e)?;
        }
        Ok(())
    }
}
