//! Typed policy configuration: [`QuantumConfig`], [`MlpConfig`] and the [`PolicyConfig`]
//! choice between them. All deserialise with `deny_unknown_fields` and fill omitted
//! fields with the spec defaults (`#[serde(default)]`).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::PolicyError;
use crate::device::{DeviceConfig, DeviceLayout};

/// Kind of one trainable layer of a Q-layer (TorchQuantum's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum LayerKind {
    /// `"u3cu3"` (TorchQuantum `U3CU3Layer0`): a U3 on every qubit, then a CU3 on each ring
    /// pair `(0,1), (1,2), …, (q−1,0)`, control first. `6q` angles for `q ≥ 2`.
    #[default]
    U3Cu3,
    /// `"cu3"` (TorchQuantum `CU3Layer0`): the CU3 ring only — the paper's literal
    /// "made up of Controlled U3 gates". `3q` angles; needs `q ≥ 2`.
    Cu3,
}

impl LayerKind {
    /// The configuration name (`"u3cu3"` or `"cu3"`).
    pub fn name(self) -> &'static str {
        match self {
            LayerKind::U3Cu3 => "u3cu3",
            LayerKind::Cu3 => "cu3",
        }
    }
}

impl FromStr for LayerKind {
    type Err = PolicyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "u3cu3" => Ok(LayerKind::U3Cu3),
            "cu3" => Ok(LayerKind::Cu3),
            other => Err(PolicyError::UnknownLayerKind(other.to_string())),
        }
    }
}

impl TryFrom<String> for LayerKind {
    type Error = PolicyError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<LayerKind> for String {
    fn from(k: LayerKind) -> String {
        k.name().to_string()
    }
}

impl fmt::Display for LayerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One rotation gate of the encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum EncoderGate {
    /// `"rx"`: RX(π·x).
    Rx,
    /// `"ry"`: RY(π·x), the default.
    #[default]
    Ry,
    /// `"rz"`: RZ(π·x).
    Rz,
}

impl EncoderGate {
    /// The configuration name (`"rx"`, `"ry"` or `"rz"`).
    pub fn name(self) -> &'static str {
        match self {
            EncoderGate::Rx => "rx",
            EncoderGate::Ry => "ry",
            EncoderGate::Rz => "rz",
        }
    }
}

impl FromStr for EncoderGate {
    type Err = PolicyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "rx" => Ok(EncoderGate::Rx),
            "ry" => Ok(EncoderGate::Ry),
            "rz" => Ok(EncoderGate::Rz),
            other => Err(PolicyError::UnknownEncoderGate(other.to_string())),
        }
    }
}

impl TryFrom<String> for EncoderGate {
    type Error = PolicyError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<EncoderGate> for String {
    fn from(g: EncoderGate) -> String {
        g.name().to_string()
    }
}

impl fmt::Display for EncoderGate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The classical readout head `Q(a) = w_a · ⟨Z_a⟩ + b_a`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Head {
    /// `"trainable"`: `w` and `b` are parameters (initial `w = 1`, `b = 0`); `2A` classical
    /// parameters.
    #[default]
    Trainable,
    /// `{ fixed = { scale = s } }`: `Q(a) = s · ⟨Z_a⟩`, no classical parameters.
    Fixed {
        /// The fixed scale `s` (finite).
        scale: f64,
    },
}

/// How the quantum policy differentiates its circuit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum GradientMethod {
    /// `"adjoint"`: one forward and one backward sweep for all angles (default).
    #[default]
    Adjoint,
    /// `"parameter_shift"`: the method a real device would need (2 circuits per angle for
    /// rotations, more for controlled ones).
    ParameterShift,
    /// `{ finite_difference = { step = h } }`: symmetric difference quotient, as the paper
    /// describes.
    FiniteDifference {
        /// The step `h` (finite, > 0); default `1e-4`.
        #[serde(default = "default_fd_step")]
        step: f64,
    },
}

/// The default finite-difference step, `1e-4`.
pub const DEFAULT_FD_STEP: f64 = 1e-4;

fn default_fd_step() -> f64 {
    DEFAULT_FD_STEP
}

/// Initialisation of the gate angles (the head always starts at `w = 1`, `b = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum AngleInit {
    /// `"uniform"`: uniform in `[−π, π]`, as TorchQuantum (default).
    #[default]
    Uniform,
    /// `{ small_angle = { half_width = w } }`: uniform in `[−w, w]` (near-identity layers).
    SmallAngle {
        /// Half-width `w` of the interval (finite, ≥ 0); default `0.1`.
        #[serde(default = "default_half_width")]
        half_width: f64,
    },
}

fn default_half_width() -> f64 {
    0.1
}

/// The floating-point type the state-vector kernels compute in. Parameters, Adam's state,
/// losses and every value the policy returns stay `f64` either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// `"f64"`: double precision (default).
    #[default]
    F64,
    /// `"f32"`: single precision, as TorchQuantum's complex64 — about twice as fast, ⟨Z⟩
    /// within ~1e-6 of f64. State vector only: a circuit with noise channels is a
    /// configuration error.
    F32,
}

/// Where the noise channels of [`NoiseConfig`] go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseAfter {
    /// `"every_gate"`: after every gate, one channel of each kind on each wire the gate
    /// touches (two wires after a CU3), encoder rotations included (default).
    #[default]
    EveryGate,
    /// `"every_layer"`: one channel of each kind on every wire after each re-upload block
    /// (encoder and its trainable layers).
    EveryLayer,
}

/// Device noise of a [`crate::QuantumPolicy`] (NOISE.md): each probability in `[0, 1]`,
/// default 0 (off). With every channel probability 0 the state-vector simulator runs,
/// bit-identical to a noiseless policy; readout error works on either path.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Depolarizing probability `p`: `ρ → (1 − p) ρ + p/3 (XρX + YρY + ZρZ)`.
    pub depolarizing: f64,
    /// Amplitude-damping rate γ.
    pub amplitude_damping: f64,
    /// Phase-damping rate γ.
    pub phase_damping: f64,
    /// Symmetric readout flip probability `r` on every wire: measured `⟨Z⟩ = (1 − 2r) ⟨Z⟩`.
    pub readout: f64,
    /// Placement of the channels (default `"every_gate"`).
    pub after: NoiseAfter,
}

impl NoiseConfig {
    /// Whether any channel probability is above 0 (the density-matrix path runs).
    pub fn has_channels(&self) -> bool {
        self.depolarizing > 0.0 || self.amplitude_damping > 0.0 || self.phase_damping > 0.0
    }

    /// The channels placed after a gate (or layer) on each wire, in this order:
    /// depolarizing, amplitude damping, phase damping (those above 0).
    pub fn channels(&self) -> Vec<qsim::Channel> {
        let mut v = Vec::new();
        if self.depolarizing > 0.0 {
            v.push(qsim::Channel::Depolarizing(self.depolarizing));
        }
        if self.amplitude_damping > 0.0 {
            v.push(qsim::Channel::AmplitudeDamping(self.amplitude_damping));
        }
        if self.phase_damping > 0.0 {
            v.push(qsim::Channel::PhaseDamping(self.phase_damping));
        }
        v
    }

    fn validate(&self) -> Result<(), PolicyError> {
        for (field, p) in [
            ("noise.depolarizing", self.depolarizing),
            ("noise.amplitude_damping", self.amplitude_damping),
            ("noise.phase_damping", self.phase_damping),
            ("noise.readout", self.readout),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(invalid(field, "must lie in [0, 1]"));
            }
        }
        Ok(())
    }
}

/// Configuration of a [`crate::QuantumPolicy`]. The qubit count is the action count and the
/// number of re-uploads is `ceil(D / q)`; neither is configured here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuantumConfig {
    /// Blocks per Q-layer (default 1).
    pub n_blocks: usize,
    /// Layers per block (default 1).
    pub n_layers_per_block: usize,
    /// Kind of every layer (default `u3cu3`).
    pub layer: LayerKind,
    /// Encoder gates: re-upload `r` rotates every qubit with `encoder[r % len]` (default
    /// `["ry"]`). A list such as `["ry", "rz", "rx", "ry"]` mirrors TorchQuantum's
    /// `4x4_ryzxy` op list, where each group of `q` inputs gets its own gate.
    pub encoder: Vec<EncoderGate>,
    /// Readout head (default trainable).
    pub head: Head,
    /// Gradient method (default adjoint).
    pub gradient: GradientMethod,
    /// Angle initialisation (default uniform in `[−π, π]`).
    pub init: AngleInit,
    /// Learning rate the trainer uses for this policy (default `1e-2`).
    pub learning_rate: f64,
    /// Device noise (default: none).
    pub noise: NoiseConfig,
    /// Shots per `⟨Z⟩` estimate: 0 (default) for exact expectation values, else `N`. With
    /// `N` shots every `⟨Z⟩` the policy returns is an `N`-shot estimate; `gradient =
    /// "parameter_shift"` estimates every shifted circuit from its own `N` shots,
    /// `"adjoint"` keeps exact gradients at the shot-estimated point, and
    /// `finite_difference` is a configuration error. `"exact"` is accepted for 0.
    #[serde(deserialize_with = "shots_or_exact")]
    pub shots: u32,
    /// Precision of the simulator's kernels (default `"f64"`).
    pub precision: Precision,
    /// A calibrated device model instead of the uniform `noise` (`[policy.quantum.device]`,
    /// [`crate::device`]); absent (the default) or `name = "none"`: no device. Absent, it
    /// is not written to TOML, so configurations without it keep their text and hash.
    pub device: Option<DeviceConfig>,
}

impl Default for QuantumConfig {
    fn default() -> Self {
        QuantumConfig {
            n_blocks: 1,
            n_layers_per_block: 1,
            layer: LayerKind::U3Cu3,
            encoder: vec![EncoderGate::Ry],
            head: Head::Trainable,
            gradient: GradientMethod::Adjoint,
            init: AngleInit::Uniform,
            learning_rate: 1e-2,
            noise: NoiseConfig::default(),
            shots: 0,
            precision: Precision::F64,
            device: None,
        }
    }
}

impl QuantumConfig {
    /// Checks the configuration for `obs_dim` inputs and `action_count` actions (= qubits).
    pub fn validate(&self, obs_dim: usize, action_count: usize) -> Result<(), PolicyError> {
        if action_count == 0 {
            return Err(PolicyError::ZeroQubits);
        }
        if obs_dim == 0 {
            return Err(PolicyError::ZeroInputs);
        }
        if self.n_blocks == 0 {
            return Err(invalid("n_blocks", "must be at least 1"));
        }
        if self.n_layers_per_block == 0 {
            return Err(invalid("n_layers_per_block", "must be at least 1"));
        }
        if self.layer == LayerKind::Cu3 && action_count < 2 {
            return Err(invalid(
                "layer",
                "a cu3 layer needs at least 2 qubits (actions)",
            ));
        }
        if self.encoder.is_empty() {
            return Err(invalid("encoder", "needs at least one gate"));
        }
        if let Head::Fixed { scale } = self.head
            && !scale.is_finite()
        {
            return Err(invalid("head.fixed.scale", "must be finite"));
        }
        if let GradientMethod::FiniteDifference { step } = self.gradient
            && !(step.is_finite() && step > 0.0)
        {
            return Err(PolicyError::InvalidStep(step));
        }
        self.noise.validate()?;
        if self.shots > 0 && matches!(self.gradient, GradientMethod::FiniteDifference { .. }) {
            return Err(invalid(
                "shots",
                "cannot be combined with gradient = finite_difference (differences of shot \
                 estimates are dominated by shot noise); use adjoint or parameter_shift",
            ));
        }
        if self.precision == Precision::F32 && self.noise.has_channels() {
            return Err(invalid(
                "precision",
                "\"f32\" is for the state-vector simulator; a policy with noise channels runs \
                 the density-matrix simulator, which computes in f64 (use precision = \"f64\")",
            ));
        }
        if let AngleInit::SmallAngle { half_width } = self.init
            && !(half_width.is_finite() && half_width >= 0.0)
        {
            return Err(invalid(
                "init.small_angle.half_width",
                "must be finite and >= 0",
            ));
        }
        check_learning_rate(self.learning_rate)?;
        self.check_device(obs_dim, action_count)
    }

    /// The active device (`device` present and not `"none"`).
    pub fn active_device(&self) -> Option<&DeviceConfig> {
        self.device.as_ref().filter(|d| d.is_device())
    }

    /// A device's exclusions, its calibration, and a fixed layout (compiled: a layout that
    /// cannot hold the circuit is an error here, not at construction).
    fn check_device(&self, obs_dim: usize, action_count: usize) -> Result<(), PolicyError> {
        let Some(dev) = self.active_device() else {
            return Ok(());
        };
        dev.check_with(self)?;
        dev.load()?;
        if matches!(dev.layout, DeviceLayout::Fixed(_)) {
            let logical = crate::quantum::logical_circuit(self, obs_dim, action_count)?;
            dev.compile(&logical)?;
        }
        Ok(())
    }

    /// Number of re-uploads `ceil(obs_dim / action_count)`.
    pub fn reps(obs_dim: usize, action_count: usize) -> usize {
        obs_dim.div_ceil(action_count.max(1))
    }

    /// Angles of one layer on `q` qubits.
    pub fn angles_per_layer(&self, q: usize) -> usize {
        let ring = if q >= 2 { q } else { 0 };
        match self.layer {
            LayerKind::U3Cu3 => 3 * q + 3 * ring,
            LayerKind::Cu3 => 3 * ring,
        }
    }

    /// Parameter count of the policy this configuration builds (after [`Self::validate`]).
    pub fn param_count(&self, obs_dim: usize, action_count: usize) -> crate::ParamCount {
        let reps = Self::reps(obs_dim, action_count);
        let quantum =
            reps * self.n_blocks * self.n_layers_per_block * self.angles_per_layer(action_count);
        let classical = match self.head {
            Head::Trainable => 2 * action_count,
            Head::Fixed { .. } => 0,
        };
        crate::ParamCount { quantum, classical }
    }
}

/// Configuration of an [`crate::MlpPolicy`] `D → hidden… → A` with ReLU.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpConfig {
    /// Hidden layer widths (default `[64, 64]`; may be empty for a linear map).
    pub hidden: Vec<usize>,
    /// Learning rate the trainer uses for this policy (default `1e-3`).
    pub learning_rate: f64,
}

impl Default for MlpConfig {
    fn default() -> Self {
        MlpConfig {
            hidden: vec![64, 64],
            learning_rate: 1e-3,
        }
    }
}

impl MlpConfig {
    /// Checks the configuration for `obs_dim` inputs and `action_count` outputs.
    pub fn validate(&self, obs_dim: usize, action_count: usize) -> Result<(), PolicyError> {
        if action_count == 0 {
            return Err(PolicyError::ZeroActions);
        }
        if obs_dim == 0 {
            return Err(PolicyError::ZeroInputs);
        }
        if self.hidden.contains(&0) {
            return Err(invalid("hidden", "every width must be at least 1"));
        }
        check_learning_rate(self.learning_rate)
    }

    /// Number of weights and biases of `obs_dim → hidden… → action_count`.
    pub fn param_count(&self, obs_dim: usize, action_count: usize) -> crate::ParamCount {
        crate::ParamCount {
            quantum: 0,
            classical: mlp_params(obs_dim, &self.hidden, action_count),
        }
    }

    /// The parameter-matched MLP: hidden widths chosen so that the parameter count is as
    /// close as possible to `target_params` (one hidden layer if that comes within 10 %,
    /// else the closest two equal-or-not hidden layers up to width 256), learning rate `1e-3`.
    ///
    /// Errors with [`PolicyError::NoParamMatch`] if no candidate is within 10 % of the target
    /// (e.g. a target below the count of a one-unit hidden layer).
    pub fn param_matched(
        obs_dim: usize,
        action_count: usize,
        target_params: usize,
    ) -> Result<MlpConfig, PolicyError> {
        if action_count == 0 {
            return Err(PolicyError::ZeroActions);
        }
        if obs_dim == 0 {
            return Err(PolicyError::ZeroInputs);
        }
        let dist = |n: usize| n.abs_diff(target_params);
        // One hidden layer: n(h) = h (D + A + 1) + A is increasing in h.
        let mut best: Option<(usize, Vec<usize>)> = None;
        for h in 1..=target_params.max(1) {
            let n = mlp_params(obs_dim, &[h], action_count);
            if best.as_ref().is_none_or(|(d, _)| dist(n) < *d) {
                best = Some((dist(n), vec![h]));
            }
            if n > target_params {
                break;
            }
        }
        if let Some((d, hidden)) = &best
            && (*d as f64) <= 0.1 * target_params as f64
        {
            return Ok(MlpConfig {
                hidden: hidden.clone(),
                learning_rate: 1e-3,
            });
        }
        for h1 in 1..=256 {
            for h2 in 1..=256 {
                let n = mlp_params(obs_dim, &[h1, h2], action_count);
                if best.as_ref().is_none_or(|(d, _)| dist(n) < *d) {
                    best = Some((dist(n), vec![h1, h2]));
                }
                if n > target_params {
                    break;
                }
            }
        }
        match best {
            Some((d, hidden)) if (d as f64) <= 0.1 * target_params as f64 => Ok(MlpConfig {
                hidden,
                learning_rate: 1e-3,
            }),
            _ => Err(PolicyError::NoParamMatch {
                target: target_params,
            }),
        }
    }
}

/// Parameter count of an MLP `d → hidden… → a` (weights and biases).
pub(crate) fn mlp_params(d: usize, hidden: &[usize], a: usize) -> usize {
    let mut prev = d;
    let mut n = 0;
    for &h in hidden.iter().chain(std::iter::once(&a)) {
        n += prev * h + h;
        prev = h;
    }
    n
}

/// Which policy a drone's actor is. Serialised externally tagged — in TOML
/// `[policy.quantum]`, `[policy.mlp]` or `[policy.mlp_matched]` followed by the variant's
/// fields — so that it also round-trips through non-self-describing formats (postcard).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyConfig {
    /// The quantum policy.
    Quantum(QuantumConfig),
    /// An MLP with explicit hidden widths.
    Mlp(MlpConfig),
    /// The MLP whose parameter count matches (within 10 %) that of the quantum policy
    /// built from `quantum` for the same observation and action sizes.
    MlpMatched(MlpMatchedConfig),
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig::Quantum(QuantumConfig::default())
    }
}

/// Configuration of [`PolicyConfig::MlpMatched`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpMatchedConfig {
    /// The quantum configuration whose parameter count is matched (default: the default).
    pub quantum: QuantumConfig,
    /// Learning rate of the MLP (default `1e-3`).
    pub learning_rate: f64,
}

impl Default for MlpMatchedConfig {
    fn default() -> Self {
        MlpMatchedConfig {
            quantum: QuantumConfig::default(),
            learning_rate: 1e-3,
        }
    }
}

impl MlpMatchedConfig {
    /// The explicit MLP configuration this stands for at `obs_dim` inputs and
    /// `action_count` actions.
    pub fn resolve(&self, obs_dim: usize, action_count: usize) -> Result<MlpConfig, PolicyError> {
        self.quantum.validate(obs_dim, action_count)?;
        let target = self.quantum.param_count(obs_dim, action_count).total();
        let mut c = MlpConfig::param_matched(obs_dim, action_count, target)?;
        c.learning_rate = self.learning_rate;
        Ok(c)
    }
}

impl PolicyConfig {
    /// The learning rate of the configured policy.
    pub fn learning_rate(&self) -> f64 {
        match self {
            PolicyConfig::Quantum(c) => c.learning_rate,
            PolicyConfig::Mlp(c) => c.learning_rate,
            PolicyConfig::MlpMatched(c) => c.learning_rate,
        }
    }

    /// Resolves [`PolicyConfig::MlpMatched`] into the explicit [`MlpConfig`] it stands for
    /// (other variants are returned unchanged), so a run folder can record the widths.
    pub fn resolve(
        &self,
        obs_dim: usize,
        action_count: usize,
    ) -> Result<PolicyConfig, PolicyError> {
        match self {
            PolicyConfig::MlpMatched(m) => Ok(PolicyConfig::Mlp(m.resolve(obs_dim, action_count)?)),
            other => Ok(other.clone()),
        }
    }

    /// Builds the policy for `obs_dim` inputs and `action_count` actions, drawing the
    /// initial parameters from `rng`.
    pub fn build<R: rand::Rng + ?Sized>(
        &self,
        obs_dim: usize,
        action_count: usize,
        rng: &mut R,
    ) -> Result<crate::AnyPolicy, PolicyError> {
        match self {
            PolicyConfig::Quantum(c) => Ok(crate::AnyPolicy::Quantum(crate::QuantumPolicy::new(
                c.clone(),
                obs_dim,
                action_count,
                rng,
            )?)),
            PolicyConfig::Mlp(c) => Ok(crate::AnyPolicy::Mlp(crate::MlpPolicy::new(
                c.clone(),
                obs_dim,
                action_count,
                rng,
            )?)),
            PolicyConfig::MlpMatched(m) => {
                let c = m.resolve(obs_dim, action_count)?;
                Ok(crate::AnyPolicy::Mlp(crate::MlpPolicy::new(
                    c,
                    obs_dim,
                    action_count,
                    rng,
                )?))
            }
        }
    }
}

fn check_learning_rate(lr: f64) -> Result<(), PolicyError> {
    if lr.is_finite() && lr > 0.0 {
        Ok(())
    } else {
        Err(invalid("learning_rate", "must be finite and > 0"))
    }
}

fn invalid(field: &'static str, reason: &'static str) -> PolicyError {
    PolicyError::InvalidConfig { field, reason }
}

/// `shots`: a count, or the word `"exact"` for 0 (exact expectation values).
fn shots_or_exact<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    // binary formats (postcard checkpoints) carry the number; only text formats accept the word
    if !d.is_human_readable() {
        return u32::deserialize(d);
    }
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Shots {
        Count(u32),
        Word(String),
    }
    match Shots::deserialize(d)? {
        Shots::Count(n) => Ok(n),
        Shots::Word(w) if w == "exact" => Ok(0),
        Shots::Word(w) => Err(serde::de::Error::custom(format!(
            "`{w}`: expected a shot count (an integer ≥ 0) or \"exact\""
        ))),
    }
}
