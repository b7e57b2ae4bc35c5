/// A constraint class of the dynamic safety margin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// Actuator saturation `|τ_i| ≤ τ_max,i`.
    Torque,
    /// Operating region `q_min ≤ q ≤ q_max`.
    JointPosition,
    /// Joint speeds `|q̇_i| ≤ q̇_max,i`.
    JointSpeed,
    /// End-effector linear speed `‖v_ee‖ ≤ v_max`.
    EeLinearSpeed,
    /// End-effector angular speed `‖ω_ee‖ ≤ ω_max`.
    EeAngularSpeed,
    /// Robot–obstacle distances (walls, spheres, cylinders, capsules, boxes).
    Obstacles,
    /// Robot–human distances.
    Humans,
    /// Distances between robot shapes.
    SelfCollision,
    /// The terminal energy (invariance) condition.
    Terminal,
    /// The prediction itself diverged (a non-finite or exploding state, or a mass
    /// matrix the blown-up state made singular): Δ = 0, and nothing else is judged.
    /// Its `Δ_c` is `+inf` otherwise, `−inf` when it limits.
    Diverged,
}

/// Every class, in reporting order (ties in the limiting class go to the first).
pub const CLASSES: [Class; 10] = [
    Class::Torque,
    Class::JointPosition,
    Class::JointSpeed,
    Class::EeLinearSpeed,
    Class::EeAngularSpeed,
    Class::Obstacles,
    Class::Humans,
    Class::SelfCollision,
    Class::Terminal,
    Class::Diverged,
];

impl Class {
    /// The class's name as in the configuration and `info` (`"torque"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Class::Torque => "torque",
            Class::JointPosition => "joint_position",
            Class::JointSpeed => "joint_speed",
            Class::EeLinearSpeed => "ee_linear_speed",
            Class::EeAngularSpeed => "ee_angular_speed",
            Class::Obstacles => "obstacles",
            Class::Humans => "humans",
            Class::SelfCollision => "self_collision",
            Class::Terminal => "terminal",
            Class::Diverged => "diverged",
        }
    }

    /// Position in [`CLASSES`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The outcome of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DsmReport {
    /// `Δ = max(0, min_c Δ_c)`.
    pub delta: f64,
    /// `Δ_c = κ_c min_k margin_c(k)` per class, in [`CLASSES`] order; `+inf` for a class
    /// with nothing to check (no obstacle, say).
    pub class_delta: [f64; CLASSES.len()],
    /// Per class, the first sample attaining its minimum (for
    /// [`Class::Diverged`], the first diverged sample).
    pub class_sample: [usize; CLASSES.len()],
    /// Per distance class, the pair attaining the minimum (index into the distance
    /// workspace's pairs); `None` elsewhere.
    pub class_pair: [Option<usize>; CLASSES.len()],
    /// The class that limits Δ (first minimum of `class_delta`).
    pub limiting: Class,
    /// The energy threshold `E_max` used (J).
    pub energy_max: f64,
    /// The predicted closed-loop energy at the last sample (J); NaN if the prediction
    /// diverged before it.
    pub energy_terminal: f64,
    /// Number of samples `N + 1`.
    pub samples: usize,
}

impl DsmReport {
    /// The first sample attaining the limiting class's minimum.
    pub fn limiting_sample(&self) -> usize {
        self.class_sample[self.limiting.index()]
    }

    /// The pair behind the limiting class, if it is a distance class.
    pub fn limiting_pair(&self) -> Option<usize> {
        self.class_pair[self.limiting.index()]
    }
}
